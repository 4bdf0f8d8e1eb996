"""Offline fixtures for the `juicer_dp` tests: a tiny random CLIP, tiny configs, datasets and a checkpoint.

Everything here is built locally with fixed seeds; nothing is downloaded. The session-scoped fixtures
(`tiny_clip_dir`, `tiny_dataset`, `trained_checkpoint`) are shared so that later tests, e.g. a
`lerobot-eval` round trip, can reuse the same trained checkpoint without training again.
"""

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
from lerobot_juicer.testing.random_clip import character_vocab, save_random_clip

SO100_JOINTS = [
    "shoulder_pan.pos",
    "shoulder_lift.pos",
    "elbow_flex.pos",
    "wrist_flex.pos",
    "wrist_roll.pos",
    "gripper.pos",
]
CAMERAS = ("observation.images.front", "observation.images.wrist")
TINY_IMAGE_SHAPE = (3, 32, 32)
TASKS = ("insert the peg into the hole", "screw the bulb into the socket")

# Small enough to train in seconds on two cores, structured like the defaults (two U-Net stages).
TINY_POLICY_OVERRIDES = {
    "horizon": 8,
    "n_action_steps": 4,
    "down_dims": (16, 32),
    "kernel_size": 3,
    "n_groups": 4,
    "diffusion_step_embed_dim": 16,
    "image_feature_dim": 16,
    "text_feature_dim": 16,
    "num_train_timesteps": 20,
    "num_inference_steps": 4,
    "device": "cpu",
}


def write_tiny_clip(directory: Path, seed: int = 0) -> Path:
    """Writes a randomly initialised two-layer CLIP text model and a character-level CLIP tokenizer."""
    tiny = {
        "vocab_size": len(character_vocab()),
        "hidden_size": 32,
        "intermediate_size": 64,
        "num_hidden_layers": 2,
        "num_attention_heads": 2,
        "max_position_embeddings": 77,
    }
    return save_random_clip(directory, text_config=tiny, seed=seed)


def policy_features(
    cameras: tuple[str, ...] = CAMERAS, image_shape: tuple[int, ...] = TINY_IMAGE_SHAPE, action_dim: int = 6
) -> tuple[dict[str, PolicyFeature], dict[str, PolicyFeature]]:
    """Input and output features of an SO-100 style setup (6-D state, `action_dim`-D action)."""
    inputs = {key: PolicyFeature(type=FeatureType.VISUAL, shape=image_shape) for key in cameras}
    inputs[OBS_STATE] = PolicyFeature(type=FeatureType.STATE, shape=(6,))
    outputs = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))}
    return inputs, outputs


def write_tiny_dataset(
    root: Path,
    repo_id: str = "local/juicer_tiny",
    n_episodes: int = 4,
    frames_per_episode: int | tuple[int, ...] = 24,
    image_shape: tuple[int, int, int] = TINY_IMAGE_SHAPE,
    tasks: tuple[str, ...] = TASKS,
    seed: int = 0,
):
    """Writes a LeRobot dataset with the SO-100 contract: 6 joints, front and wrist cameras, a task per frame.

    Episodes alternate between `tasks`; the actions of each task drift in a different direction so a
    policy has something task-dependent to learn. Images are stored as PNG frames (no video encoding).
    `frames_per_episode` is one length for every episode or one per episode.
    """
    from lerobot.datasets import LeRobotDataset

    channels, height, width = image_shape
    features = {
        OBS_STATE: {"dtype": "float32", "shape": (6,), "names": SO100_JOINTS},
        ACTION: {"dtype": "float32", "shape": (6,), "names": SO100_JOINTS},
        **{
            key: {
                "dtype": "image",
                "shape": (height, width, channels),
                "names": ["height", "width", "channels"],
            }
            for key in CAMERAS
        },
    }
    dataset = LeRobotDataset.create(
        repo_id=repo_id, fps=30, features=features, root=root, robot_type="so100", use_videos=False
    )
    rng = np.random.default_rng(seed)
    lengths = (
        (frames_per_episode,) * n_episodes if isinstance(frames_per_episode, int) else frames_per_episode
    )
    for episode, n_frames in enumerate(lengths):
        task = tasks[episode % len(tasks)]
        direction = 1.0 if episode % len(tasks) == 0 else -1.0
        state = rng.uniform(-10, 10, 6).astype(np.float32)
        for _ in range(n_frames):
            action = (state + direction * 5.0).astype(np.float32)
            frame = {OBS_STATE: state, ACTION: action, "task": task}
            for key in CAMERAS:
                frame[key] = rng.integers(0, 256, (height, width, channels), dtype=np.uint8)
            dataset.add_frame(frame)
            state = (state + direction * rng.uniform(0, 1, 6)).astype(np.float32)
        dataset.save_episode()
    dataset.finalize()
    return dataset


def lerobot_train_command(dataset_root: Path, repo_id: str, clip_dir: Path, output_dir: Path, steps: int):
    """The `lerobot-train` call that trains a tiny `juicer_dp` on the tiny dataset (CPU, no Hub)."""
    tiny = {**TINY_POLICY_OVERRIDES, "down_dims": "[16,32]"}
    return [
        str(Path(sys.executable).parent / "lerobot-train"),
        "--policy.type=juicer_dp",
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={dataset_root}",
        f"--policy.text_encoder={clip_dir}",
        *(f"--policy.{key}={value}" for key, value in tiny.items()),
        "--policy.push_to_hub=false",
        f"--output_dir={output_dir}",
        f"--steps={steps}",
        f"--save_freq={steps}",
        "--batch_size=4",
        "--num_workers=0",
        "--log_freq=1",
        "--wandb.enable=false",
        "--env_eval_freq=0",
    ]


@pytest.fixture(scope="session")
def train_command() -> Callable[..., list[str]]:
    """`lerobot_train_command`, for tests that call `lerobot-train` themselves."""
    return lerobot_train_command


@pytest.fixture(scope="session")
def tiny_clip_dir(tmp_path_factory) -> Path:
    return write_tiny_clip(tmp_path_factory.mktemp("tiny_clip"))


@pytest.fixture
def make_config(tiny_clip_dir) -> Callable[..., JuicerDPConfig]:
    """Factory for tiny configs: `camera_keys`, `image_shape` and `action_dim` set the features, keyword
    arguments override config fields."""

    def factory(
        camera_keys=CAMERAS, action_dim=6, image_shape=TINY_IMAGE_SHAPE, **overrides
    ) -> JuicerDPConfig:
        inputs, outputs = policy_features(camera_keys, image_shape, action_dim)
        fields = {**TINY_POLICY_OVERRIDES, "text_encoder": str(tiny_clip_dir), **overrides}
        return JuicerDPConfig(input_features=inputs, output_features=outputs, **fields)

    return factory


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """(root, repo_id) of the tiny SO-100 dataset written once per session."""
    root = tmp_path_factory.mktemp("datasets") / "juicer_tiny"
    write_tiny_dataset(root)
    return root, "local/juicer_tiny"


@pytest.fixture(scope="session")
def trained_checkpoint(tmp_path_factory, tiny_dataset, tiny_clip_dir) -> Path:
    """Trains a tiny policy with the real `lerobot-train` for a few steps; returns its `pretrained_model`."""
    root, repo_id = tiny_dataset
    output_dir = tmp_path_factory.mktemp("train") / "run"
    steps = 4
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        lerobot_train_command(root, repo_id, tiny_clip_dir, output_dir, steps),
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert result.returncode == 0, f"lerobot-train failed:\n{result.stdout[-3000:]}\n{result.stderr[-6000:]}"
    checkpoint = output_dir / "checkpoints" / f"{steps:06d}" / "pretrained_model"
    assert checkpoint.is_dir(), f"no checkpoint at {checkpoint}:\n{result.stderr[-3000:]}"
    return checkpoint


@pytest.fixture(autouse=True)
def single_torch_thread():
    """Tiny models run fastest on one thread; OpenMP spinning on a shared 2-core box costs up to 50x."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
