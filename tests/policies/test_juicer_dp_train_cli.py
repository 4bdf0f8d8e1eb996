"""`lerobot-train` trains `juicer_dp` from a local dataset, and its checkpoint reloads like `--policy.path`."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.datasets import LeRobotDataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy

CAMERAS = {"observation.images.front", "observation.images.wrist"}  # those of the tiny dataset

REPO_ROOT = Path(__file__).resolve().parents[2]

# Each test starts a full `lerobot-train` process (or needs the fixture that does): 10-40 s here.
pytestmark = pytest.mark.slow


def test_lerobot_train_writes_a_complete_checkpoint(trained_checkpoint):
    names = {path.name for path in trained_checkpoint.iterdir()}
    assert {"config.json", "model.safetensors", "train_config.json"} <= names
    assert {"policy_preprocessor.json", "policy_postprocessor.json"} <= names
    config = PreTrainedConfig.from_pretrained(trained_checkpoint)
    assert config.type == "juicer_dp" and set(config.image_features) == CAMERAS
    assert "juicer_dp_task_processor" in (trained_checkpoint / "policy_preprocessor.json").read_text()


def test_checkpoint_reloads_like_policy_path_and_acts(trained_checkpoint, tiny_dataset):
    """Mirrors lerobot-eval: make_policy from the checkpoint's config, processors from the checkpoint."""
    root, repo_id = tiny_dataset
    dataset = LeRobotDataset(repo_id, root=root)
    config = PreTrainedConfig.from_pretrained(trained_checkpoint)
    config.pretrained_path = trained_checkpoint
    policy = make_policy(config, ds_meta=dataset.meta)
    assert isinstance(policy, JuicerDPPolicy) and not policy.training
    preprocessor, postprocessor = make_pre_post_processors(config, pretrained_path=str(trained_checkpoint))

    frame = dataset[0]
    observation = {key: frame[key] for key in (*CAMERAS, OBS_STATE)}
    observation["task"] = frame["task"]
    actions = []
    policy.reset()
    for _ in range(config.n_action_steps + 1):
        with torch.inference_mode():
            action = policy.select_action(preprocessor(dict(observation)))
        actions.append(postprocessor(action))
    assert all(a.shape == (1, 6) and torch.isfinite(a).all() for a in actions)
    # Unnormalised back to the dataset's joint range (degrees), not left in [-1, 1].
    low, high = dataset.meta.stats[ACTION]["min"], dataset.meta.stats[ACTION]["max"]
    stacked = torch.cat(actions)
    assert (stacked >= torch.as_tensor(low) - 1e-3).all() and (stacked <= torch.as_tensor(high) + 1e-3).all()


def test_shipped_cpu_config_trains_through_config_path(tmp_path, tiny_dataset, tiny_clip_dir, train_command):
    """The README's `--config_path=$(juicer-config juicer_dp_cpu)` command (shortened, tiny text encoder)."""
    root, repo_id = tiny_dataset
    lookup = [sys.executable, "-m", "lerobot_juicer.configs", "juicer_dp_cpu"]
    config_file = subprocess.run(lookup, capture_output=True, text=True, check=True, cwd=REPO_ROOT).stdout
    command = [
        train_command(root, repo_id, tiny_clip_dir, tmp_path, 1)[0],  # the lerobot-train executable
        f"--config_path={config_file.strip()}",
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={root}",
        f"--policy.text_encoder={tiny_clip_dir}",
        f"--output_dir={tmp_path / 'run'}",
        "--steps=2",
        "--save_freq=2",
        "--batch_size=4",
        "--num_workers=0",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-4000:]
    saved = PreTrainedConfig.from_pretrained(tmp_path / "run" / "checkpoints" / "000002" / "pretrained_model")
    # State-only: the dataset's cameras are dropped from the policy's inputs, the small U-Net is kept.
    assert saved.image_features == {} and tuple(saved.down_dims) == (64, 128, 256)
