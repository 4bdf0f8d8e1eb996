"""Open-loop replay of a simulation-recorded dataset: do its `action`s reproduce its `sim_state`s?

An episode is replayed in the env of the dataset's `meta/juicer_env.json`, set to the episode's first
stored state, by stepping its stored (float32) actions. A policy trained on the dataset learns the motion
the scene actually followed only if the replay retraces every stored state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from lerobot_juicer.datagen.dataset.columns import read_columns
from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset
from lerobot_juicer.envs.env import STATE_SPEC


@dataclass(frozen=True)
class Replay:
    episode: int
    frames: int
    exact: bool  # every replayed state equals the stored one bit for bit
    largest_gap_m: float  # the farthest any body of the scene got from its recorded position
    solved: bool  # the task's success at the replay's last step


def replay_dataset(root: Path, repo_id: str = "local/replay") -> list[Replay]:
    """Every episode of the dataset at `root`, replayed."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    table = read_columns(LeRobotDataset(repo_id, root=root), ["episode_index", "sim_state", "action"])
    env = env_from_dataset(root, obs_type="state")
    rows = table["episode_index"]
    return [
        replay_episode(env, int(ep), table["sim_state"][rows == ep], table["action"][rows == ep])
        for ep in np.unique(rows)
    ]


def replay_episode(env, episode: int, states: np.ndarray, actions: np.ndarray) -> Replay:
    """`states[i]` is the state `actions[i]` was taken in."""
    env.reset(seed=0)
    env.set_state(states[0])
    scratch = mujoco.MjData(env.model)  # body positions of any state, the env's own data untouched
    exact, gap, solved = True, 0.0, False
    for i, action in enumerate(actions):
        _, _, terminated, truncated, info = env.step(action)
        solved = bool(info.get("is_success", False))
        if i + 1 < len(states):
            replayed = env.get_state()
            exact = exact and np.array_equal(replayed, states[i + 1])
            apart = _body_positions(scratch, replayed) - _body_positions(scratch, states[i + 1])
            gap = max(gap, float(np.abs(apart).max()))
        if terminated or truncated:
            break
    return Replay(episode, len(actions), exact, gap, solved)


def _body_positions(data: mujoco.MjData, state: np.ndarray) -> np.ndarray:
    """World positions of every body in `state`, computed on `data`."""
    mujoco.mj_setState(data.model, data, state[: mujoco.mj_stateSize(data.model, STATE_SPEC)], STATE_SPEC)
    mujoco.mj_kinematics(data.model, data)
    return data.xpos.copy()
