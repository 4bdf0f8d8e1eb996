"""A `lerobot-record --robot.type=juicer_sim` dataset made simulation-recorded: its `sim_state` column.

The dataset itself keeps the real follower's features (a policy trained on it runs on the real arm), so
the simulation states come from the robot's `--robot.state_log` file: one state per `get_observation`,
in call order, including observations that were never saved (reset periods, re-recorded episodes).
`lerobot-record` saves each episode's frames from consecutive observations, so every episode is the
one run of consecutive log entries, after the previous episode's, whose joint positions equal its
`observation.state`; those states become its `sim_state`, and the log's env settings become
`meta/juicer_env.json`. `juicer-annotate --states=<log>` does this before annotating.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_juicer.datagen.dataset.columns import read_columns

logger = logging.getLogger(__name__)

# `observation.state` is float32: joints agree with the log's float64 ones to its rounding.
JOINT_ATOL = 1e-3


@dataclass(frozen=True)
class StateLog:
    """A juicer_sim state log (see `JuicerSim._write_state_log`)."""

    state: np.ndarray  # (n, state_size) float64
    joints: np.ndarray  # (n, motors) in the follower's units
    env: dict  # task, robot, image_size, fps, randomness
    cameras: list[str]

    @classmethod
    def load(cls, path: Path) -> StateLog:
        try:
            log = np.load(path)
            cameras = json.loads(str(log["cameras"])) if "cameras" in log else None
            return cls(log["state"], log["joints"], json.loads(str(log["env"])), cameras)
        except (OSError, KeyError, ValueError) as e:
            raise ValueError(
                f"{path} is not a juicer_sim state log (written by --robot.state_log=…): {e}"
            ) from e

    def env_kwargs(self) -> dict:
        """`JuicerEnv` settings whose observations have the recorded dataset's features."""
        from lerobot_juicer.envs.scene import CAMERAS

        cameras = list(CAMERAS) if self.cameras is None else self.cameras
        if cameras and sorted(cameras) != sorted(CAMERAS):
            raise ValueError(
                f"the log's robot had cameras {cameras}: the simulation renders either all of "
                f"{', '.join(CAMERAS)} or none; record with --robot.cameras=[{','.join(CAMERAS)}] or []"
            )
        obs_type = "pixels_agent_pos" if cameras else "state"
        return {**self.env, "obs_type": obs_type, "action_space": "joint", "terminate_on_success": False}


def episode_offsets(log_joints: np.ndarray, episodes: list[np.ndarray]) -> list[int]:
    """First log row of each episode: the first run of consecutive rows after the previous episode's
    that equals the episode's joint positions. Raises ValueError when one has no run, or several that
    disagree in state (an episode in which the arm never moved)."""
    offsets, start = [], 0
    for ep, joints in enumerate(episodes):
        n = len(joints)
        first = np.flatnonzero(
            np.abs(log_joints[start : len(log_joints) - n + 1] - joints[0]).max(1) < JOINT_ATOL
        )
        runs = [
            start + int(s)
            for s in first
            if np.abs(log_joints[start + s : start + s + n] - joints).max() < JOINT_ATOL
        ]
        if not runs:
            raise ValueError(
                f"episode {ep} ({n} frames) is not in the state log after row {start}: was the dataset "
                "recorded in the session that wrote this log?"
            )
        offsets.append(runs[0])
        start = runs[0] + n
        if len(runs) > 1 and runs[1] < start:
            raise ValueError(
                f"episode {ep} matches the state log at rows {runs[:3]}: its joints do not say which "
                "observations it saved (the arm did not move)"
            )
    return offsets


def recorded_states(dataset, log: StateLog) -> np.ndarray:
    """`sim_state` of every frame, in the dataset's row order."""
    table = read_columns(dataset, ["episode_index", "frame_index", "observation.state"])
    episodes, frames = table["episode_index"], table["frame_index"]
    joints = table["observation.state"].astype(np.float64)
    order = sorted(np.unique(episodes))
    per_episode = []
    for ep in order:
        rows = np.flatnonzero(episodes == ep)
        per_episode.append(joints[rows[np.argsort(frames[rows])]])
    offsets = dict(zip(order, episode_offsets(log.joints, per_episode), strict=True))
    return np.stack([log.state[offsets[e] + f] for e, f in zip(episodes, frames, strict=True)])


def attach_sim_states(dataset, log_path: Path):
    """Add `sim_state` (and `meta/juicer_env.json`) to a juicer_sim recording; returns it reloaded."""
    from lerobot_juicer.datagen.dataset.editing import edit_in_place
    from lerobot_juicer.datagen.dataset.env_sidecar import write_env_config

    if "sim_state" in dataset.features:
        raise ValueError(f"dataset {dataset.root} already has a `sim_state` column")
    log = StateLog.load(Path(log_path))
    env_kwargs = log.env_kwargs()
    states = recorded_states(dataset, log)
    write_env_config(dataset.root, env_kwargs, generator="lerobot-record --robot.type=juicer_sim")
    info = {"dtype": "float64", "shape": (states.shape[1],), "names": None}
    edited = edit_in_place(dataset, add={"sim_state": (states, info)}, suffix="attaching")
    logger.info("attached %d simulation states from %s to %s", len(states), log_path, edited.root)
    return edited
