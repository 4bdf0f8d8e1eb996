"""The first problems a `juicer_dp` user meets end in one message that names the ways out."""

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import torchvision
from lerobot.datasets import EpisodeAwareSampler, LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy

from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy, TextEncoderUnavailableError
from tests.policies.conftest import write_tiny_dataset
from tests.policies.test_juicer_dp_policy import FRONT, WRIST, observation

REPO_ROOT = Path(__file__).resolve().parents[2]

# Builds the policy with the default text encoder, as `lerobot-train --policy.type=juicer_dp` does.
BUILD_DEFAULT_POLICY = """
from lerobot.configs import FeatureType, PolicyFeature
from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy
config = JuicerDPConfig(
    device="cpu",
    input_features={"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(6,))},
    output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(6,))},
    cameras=[],
)
assert config.text_encoder == "openai/clip-vit-base-patch32"
JuicerDPPolicy(config)
"""


def test_uncached_default_text_encoder_offline_names_the_three_ways_out(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("HF_HUB_CACHE", "TRANSFORMERS_CACHE")}
    env.update(HF_HOME=str(tmp_path / "empty_hf_home"), HF_HUB_OFFLINE="1", TRANSFORMERS_OFFLINE="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), env.get("PYTHONPATH", "")])
    result = subprocess.run(
        [sys.executable, "-c", BUILD_DEFAULT_POLICY], capture_output=True, text=True, env=env, timeout=300
    )
    assert result.returncode != 0
    last_line = result.stderr.strip().splitlines()[-1]
    assert last_line.startswith("lerobot_juicer.policies.juicer_dp.language_juicer_dp.TextEncoderUnavailable")
    for way_out in (
        "--policy.text_encoder=<local dir>",
        "`hf download openai/clip-vit-base-patch32`",
        "--policy.use_language=false",
    ):
        assert way_out in last_line
    assert "not in the Hugging Face cache" in last_line
    # transformers' own traceback (its chained connection errors) is not shown.
    assert "During handling" not in result.stderr and "direct cause" not in result.stderr


def test_text_encoder_folder_missing_or_empty_is_named(make_config, tmp_path):
    missing = tmp_path / "no_clip_here"
    with pytest.raises(TextEncoderUnavailableError, match=f"'{missing}' does not exist.*use_language=false"):
        JuicerDPPolicy(make_config(text_encoder=str(missing)))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(TextEncoderUnavailableError, match="holds no loadable CLIP text model"):
        JuicerDPPolicy(make_config(text_encoder=str(empty)))


def test_camera_size_mismatch_names_env_size_and_resize_and_both_work(make_config):
    """The policy was built for 32x32 images; the env renders 48x48."""
    config = make_config()
    policy = JuicerDPPolicy(config).eval()
    big = {**observation(config), **{key: torch.rand(2, 3, 48, 48) for key in (FRONT, WRIST)}}
    with pytest.raises(ValueError) as error:
        policy.select_action(big)
    message = str(error.value)
    assert "--env.observation_height=32 --env.observation_width=32" in message
    assert "--policy.resize_shape=[32,32]" in message

    # The second way out: the same weights with resize_shape set at evaluation take the 48x48 images and
    # act as the original policy does on those images resized to 32x32.
    resized = JuicerDPPolicy(make_config(resize_shape=(32, 32))).eval()
    resized.load_state_dict(policy.state_dict())
    resize = torchvision.transforms.Resize((32, 32))
    small = {**big, **{key: resize(big[key]) for key in (FRONT, WRIST)}}
    policy.reset()
    with torch.no_grad():
        torch.testing.assert_close(resized.select_action(big), policy.select_action(small))


def test_short_episodes_warn_with_dataset_name_and_counts(make_config, tmp_path, caplog):
    """Episodes of 3, 6 and 30 frames with drop_n_last_frames = 8 - 4 - 1 + 1 = 4."""
    root = tmp_path / "short"
    write_tiny_dataset(root, repo_id="local/short_episodes", frames_per_episode=(3, 6, 30))
    meta = LeRobotDatasetMetadata("local/short_episodes", root=root)
    config = make_config()
    assert config.drop_n_last_frames == 4
    with caplog.at_level(logging.WARNING):
        make_policy(config, ds_meta=meta)
    [message] = [r.getMessage() for r in caplog.records if "drop_n_last_frames=4" in r.getMessage()]
    assert "'local/short_episodes'" in message
    assert "1 of 3 episodes" in message and "11 of 39 frames (28 %)" in message
    # The counts are LeRobot's: its training sampler draws from the other 39 - 11 frames.
    sampler = EpisodeAwareSampler(
        meta.episodes["dataset_from_index"], meta.episodes["dataset_to_index"], drop_n_last_frames=4
    )
    assert len(sampler) == 39 - 11


def test_long_enough_episodes_do_not_warn(make_config, tiny_dataset, caplog):
    root, repo_id = tiny_dataset  # 4 episodes of 24 frames: 4 of 24 frames per episode are never a start
    with caplog.at_level(logging.WARNING):
        make_policy(make_config(), ds_meta=LeRobotDatasetMetadata(repo_id, root=root))
    assert not [r for r in caplog.records if "drop_n_last_frames" in r.getMessage()]
