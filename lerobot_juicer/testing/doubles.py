"""Test doubles that exercise the real recorder and writer at almost no cost (tests and benchmarks)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


class HoldPoseExpert:
    """Holds the robot's home pose for `steps` steps, optionally sleeping per step (tests, benchmarks)."""

    def __init__(self, steps: int, sleep_s: float = 0.0):
        self.steps, self.sleep_s = steps, sleep_s
        self._left, self._home = 0, None

    def reset(self, env, rng) -> None:
        self._left, self._home = self.steps, np.asarray(env.robot.home, dtype=np.float64)

    def act(self, observation):
        if self._left == 0:
            return None
        if self.sleep_s:
            time.sleep(self.sleep_s)
        self._left -= 1
        return self._home


@dataclass(frozen=True)
class HoldPoseFactory:
    """Factory of `HoldPoseExpert`s: the cheapest real expert, for tests and writer benchmarks."""

    steps: int = 10
    sleep_s: float = 0.0

    def __call__(self, env) -> HoldPoseExpert:
        return HoldPoseExpert(self.steps, self.sleep_s)


def record_holding_episodes(root, repo_id: str, episodes: int = 1, steps: int = 8, **env_fields):
    """`episodes` pose-holding episodes written to `root` by the real runner and writer (every attempt
    kept, one attempt each), in a peg_in_hole env built from `JuicerAssemblyEnvConfig(**env_fields)`."""
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate_for_env
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(**{"task": "peg_in_hole", **env_fields})
    dataset = DatasetConfig(repo_id=repo_id, root=root, num_episodes=episodes)
    gen = GenerationConfig(dataset=dataset, keep_failures=True, max_attempts=1)
    return generate_for_env(gen, env_cfg, ExpertProducer(HoldPoseFactory(steps)), generator="test")


@dataclass
class NodeTaggedProducer:
    """Wraps a producer: each episode's metadata names the Ray node that recorded it (`ray_node`, or
    `local` outside Ray), and with `started_dir` a file `<index>-<node>` is written as each episode
    starts, so a test can kill a node while it has an episode in flight. Then sleeps `pause_s`."""

    inner: object
    started_dir: str | None = None
    pause_s: float = 0.0

    def __call__(self, env, seed: int, index: int = 0):
        from pathlib import Path

        node = _ray_node()
        if self.started_dir:
            (Path(self.started_dir) / f"{index}-{node}").touch()
        episode = self.inner(env, seed=seed, index=index)
        episode.metadata["ray_node"] = node
        time.sleep(self.pause_s)
        return episode


def _ray_node() -> str:
    try:
        import ray

        if ray.is_initialized():
            return ray.get_runtime_context().get_node_id()
    except ImportError:
        pass
    return "local"
