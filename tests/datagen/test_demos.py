"""`juicer-demos` writes whole demonstrations: every episode ends released, the part assembled and untouched."""

import mujoco
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.dataset.config import DatasetConfig
from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset
from lerobot_juicer.datagen.dataset.replay import replay_dataset
from lerobot_juicer.datagen.demos import DemosConfig, run
from lerobot_juicer.datagen.experts.primitives.grasp import GRIPPER_OPEN
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.envs.tasks.assembly import at_rest, in_place, touches


def _robot_clearance(env, part: str) -> float:
    """Smallest distance between any robot geom and the part's geoms (capped at 5 cm)."""
    fromto = np.zeros(6)
    return min(
        mujoco.mj_geomDistance(env.model, env.data, int(r), int(g), 0.05, fromto)
        for r in np.flatnonzero(env.robot_geoms)
        for g in np.flatnonzero(env.model.geom_bodyid == env.model.body(f"part/{part}").id)
    )


def _last_frames(ds: LeRobotDataset) -> list[dict]:
    ends = ds.meta.episodes["dataset_to_index"]
    return [ds[int(end) - 1] for end in ends]


@pytest.mark.parametrize(
    ("task", "episodes"),
    [("peg_in_hole", 2), pytest.param("one_leg", 1, marks=pytest.mark.slow)],
)
def test_every_demonstration_ends_released_with_the_part_assembled_and_untouched(tmp_path, task, episodes):
    root = tmp_path / task
    cfg = DemosConfig(
        dataset=DatasetConfig(repo_id=f"local/{task}", root=root, num_episodes=episodes),
        env=JuicerAssemblyEnvConfig(task=task, robot="so100", obs_type="state"),
        max_attempts=1,
    )
    report = run(cfg)
    assert report.episodes_written == episodes, report.failure_reasons
    ds = LeRobotDataset(f"local/{task}", root=root)
    env = env_from_dataset(root, obs_type="state")
    env.reset(seed=0)
    assembly = env.task_impl.assemblies[0]
    open_command = GRIPPER_OPEN[env.robot.gripper.kind]
    for last in _last_frames(ds):
        # The gripper command of the last action is open, as the release left it (the retreat keeps it).
        assert last["action"][-1].item() >= open_command - 1e-3, last["action"]
        env.set_state(last["sim_state"].numpy())
        assert in_place(env.model, env.data, assembly)
        assert not touches(env.model, env.data, assembly.child, env.robot_geoms)
        assert at_rest(env.model, env.data, assembly)
        assert env.info()["is_success"]
        # The hand has backed away (the retreat): the fixed jaw that held the part is well clear of it.
        assert _robot_clearance(env, assembly.child) > 0.005


def test_demonstrations_replay_from_their_stored_states_and_actions_bit_for_bit(peg_demos):
    """What a policy is trained on is the motion the scene followed: each episode's stored float32 actions,
    stepped from its first stored state, give every later stored float64 state exactly."""
    replays = replay_dataset(peg_demos, "local/peg_demos")
    assert len(replays) == 2
    for replay in replays:
        assert replay.exact and replay.largest_gap_m == 0.0 and replay.solved, replay
