"""Language conditions by default: instructions one word apart, embedded nearly parallel by CLIP, give
clearly different actions after a short CPU run of `lerobot-train --policy.type=juicer_dp`; and the
instructions it cannot serve well are named in warnings."""

import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs import PreTrainedConfig
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
from lerobot_juicer.policies.juicer_dp.language_juicer_dp import CachedTextEncoder, TextStandardizer
from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy
from lerobot_juicer.testing.two_task import (
    TARGET,
    TASK_A,
    TASK_B,
    per_task_mean_actions,
    write_parallel_clip,
    write_two_task_dataset,
)

# lerobot-train's steps and batch size in the end-to-end check: what a short CPU run uses.
TRAIN_STEPS = 200
BATCH_SIZE = 4
TOLERANCE = 0.2  # per-task mean action vs its target, in dataset units (the targets are 1.5 apart)


def _nearly_parallel(generator: torch.Generator, n: int, dim: int, cosine: float) -> torch.Tensor:
    """`n` random vectors whose pairwise cosine is about `cosine`: one shared direction plus small parts."""
    shared = torch.randn(dim, generator=generator)
    own = torch.randn(n, dim, generator=generator)
    own = own / own.norm(dim=1, keepdim=True) * shared.norm() * ((1 - cosine) / cosine) ** 0.5
    return shared + own


def test_standardisation_makes_two_nearly_parallel_embeddings_opposite():
    embeddings = _nearly_parallel(torch.Generator().manual_seed(0), 2, 512, 0.99)
    assert F.cosine_similarity(embeddings[0], embeddings[1], dim=0) > 0.985
    norm = TextStandardizer(512)
    features = norm(embeddings)
    torch.testing.assert_close(features, embeddings)  # the identity until fitted
    norm.fit(embeddings)
    features = norm(embeddings)
    assert F.cosine_similarity(features[0], features[1], dim=0) < -0.999
    torch.testing.assert_close(features.pow(2).mean(), torch.tensor(1.0))


def test_standardisation_of_many_and_of_one_instruction():
    embeddings = _nearly_parallel(torch.Generator().manual_seed(1), 12, 64, 0.99)
    norm = TextStandardizer(64)
    norm.fit(embeddings)
    features = norm(embeddings)
    torch.testing.assert_close(features.sum(dim=0), torch.zeros(64), atol=1e-4, rtol=0)
    torch.testing.assert_close(features.pow(2).mean(), torch.tensor(1.0))
    cosines = F.cosine_similarity(features[:, None], features[None], dim=-1)
    assert cosines[~torch.eye(12, dtype=torch.bool)].max() < 0.5

    norm.fit(embeddings[:1])  # one instruction: no spread, so its feature is zero and the scale stays 1
    assert float(norm.scale) == 1.0
    torch.testing.assert_close(norm(embeddings[:1]), torch.zeros(1, 64))


def test_policy_fits_the_standardisation_on_the_dataset_instructions(tmp_path):
    root = tmp_path / "two_task"
    write_two_task_dataset(root, episodes_per_task=1, frames_per_episode=40)
    clip = write_parallel_clip(tmp_path / "clip")
    raw = CachedTextEncoder(str(clip), 77)([TASK_A, TASK_B], torch.device("cpu"))
    assert F.cosine_similarity(raw[0], raw[1], dim=0) > 0.98  # nearly parallel, as CLIP embeds them

    meta = LeRobotDatasetMetadata("local/two_task", root=root)
    config = JuicerDPConfig(device="cpu", text_encoder=str(clip))
    policy = make_policy(config, ds_meta=meta)
    assert config.instructions == [TASK_A, TASK_B]
    features = policy.model.text_norm(policy.text_encoder([TASK_A, TASK_B], torch.device("cpu")))
    assert F.cosine_similarity(features[0], features[1], dim=0) < -0.999
    buffers = policy.state_dict()
    assert {"model.text_norm.mean", "model.text_norm.scale"} <= set(buffers)
    assert not any("text_encoder" in key for key in buffers)  # the CLIP tower stays out of the checkpoint


@pytest.mark.slow
@pytest.mark.timeout(1800)  # 200 steps of the default U-Net on a shared CPU
def test_lerobot_train_defaults_follow_two_nearly_parallel_instructions(tmp_path):
    """A few hundred CPU steps with the defaults; only the flags any CPU run needs are passed."""
    root, clip, out = tmp_path / "two_task", tmp_path / "clip", tmp_path / "run"
    write_two_task_dataset(root)
    write_parallel_clip(clip)
    command = [
        str(Path(sys.executable).parent / "lerobot-train"),
        "--policy.type=juicer_dp",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        f"--policy.text_encoder={clip}",
        "--dataset.repo_id=local/two_task",
        f"--dataset.root={root}",
        f"--output_dir={out}",
        f"--steps={TRAIN_STEPS}",
        f"--save_freq={TRAIN_STEPS}",
        f"--batch_size={BATCH_SIZE}",
        "--num_workers=0",
        "--wandb.enable=false",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=1700)
    assert result.returncode == 0, result.stderr[-4000:]
    checkpoint = out / "checkpoints" / f"{TRAIN_STEPS:06d}" / "pretrained_model"
    assert PreTrainedConfig.from_pretrained(checkpoint).instructions == [TASK_A, TASK_B]

    means = per_task_mean_actions(checkpoint)
    assert abs(means[TASK_A] - TARGET) < TOLERANCE, means
    assert abs(means[TASK_B] + TARGET) < TOLERANCE, means


# ---- Warnings ----


def _messages(caplog) -> list[str]:
    return [record.getMessage() for record in caplog.records if record.levelno >= logging.WARNING]


def _write_dataset(root: Path, tasks: list[str]) -> LeRobotDatasetMetadata:
    features = {
        OBS_STATE: {"dtype": "float32", "shape": (6,), "names": None},
        ACTION: {"dtype": "float32", "shape": (6,), "names": None},
    }
    dataset = LeRobotDataset.create(
        repo_id="local/tasks", fps=10, features=features, root=root, use_videos=False
    )
    for task in tasks:
        for _ in range(40):
            dataset.add_frame(
                {OBS_STATE: np.zeros(6, np.float32), ACTION: np.zeros(6, np.float32), "task": task}
            )
        dataset.save_episode()
    dataset.finalize()
    return LeRobotDatasetMetadata("local/tasks", root=root)


def test_dataset_without_instructions_is_named(make_config, tmp_path, caplog):
    meta = _write_dataset(tmp_path / "blank", ["", "  "])
    config = make_config(camera_keys=())
    with caplog.at_level(logging.WARNING):
        make_policy(config, ds_meta=meta)
    [message] = [m for m in _messages(caplog) if "no instructions" in m]
    assert "dataset 'local/tasks'" in message and "--policy.use_language=false" in message
    assert config.instructions is None


def test_dataset_with_one_instruction_is_named(make_config, tmp_path, caplog):
    meta = _write_dataset(tmp_path / "one", ["open the drawer", "open  the drawer "])
    config = make_config(camera_keys=())
    with caplog.at_level(logging.WARNING):
        make_policy(config, ds_meta=meta)
    [message] = [m for m in _messages(caplog) if "single instruction" in m]
    assert "'open the drawer'" in message and "--policy.use_language=false" in message
    assert config.instructions == ["open the drawer"]


def test_instructions_the_policy_never_saw_are_named_once(make_config, caplog):
    config = make_config(camera_keys=(), instructions=[TASK_A, TASK_B])
    policy = JuicerDPPolicy(config).eval()
    unseen = "move the crayon box into the bottom drawer"
    with caplog.at_level(logging.WARNING):
        for task in (TASK_A, unseen, unseen, TASK_B):
            policy.reset()
            policy.select_action({OBS_STATE: torch.zeros(1, 6), "task": [task]})
    [message] = [m for m in _messages(caplog) if "not trained on" in m]
    assert repr(unseen) in message and "It knows 2:" in message and repr(TASK_A) in message


def test_truncated_instruction_is_named_with_its_length(make_config, caplog):
    config = make_config(camera_keys=(), tokenizer_max_length=16)
    policy = JuicerDPPolicy(config)
    length = len(policy.text_encoder.tokenizer(TASK_A)["input_ids"])
    assert length > 16
    with caplog.at_level(logging.WARNING):
        policy.text_encoder([TASK_A, "open it", TASK_A], torch.device("cpu"))
    [message] = [m for m in _messages(caplog) if "tokens long" in m]
    assert f"{TASK_A!r} is {length} tokens long" in message and "only its first 16" in message
    assert "--policy.tokenizer_max_length (at most 77)" in message
