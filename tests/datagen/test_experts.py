"""Scripted experts: the registry, a fast success check, and the per-robot × task success rate."""

import numpy as np
import pytest

from lerobot_juicer.datagen.episode import PlanningFailed
from lerobot_juicer.datagen.experts import EXPERTS, make_expert
from lerobot_juicer.datagen.recorder import record_episode
from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv


def _run(task: str, robot: str, seed: int, **kw):
    env = JuicerAssemblyEnv(task=task, robot=robot, obs_type="state")
    expert = make_expert(task, **kw)
    return (
        env,
        expert,
        record_episode(env, expert, seed=seed, max_steps=int(env.task_impl.episode_seconds * 30)),
    )


def test_registry_covers_the_tasks_and_rejects_unknown_ones():
    assert {"peg_in_hole", "one_leg"} <= set(EXPERTS)
    with pytest.raises(ValueError, match="peg_in_hole.*one_leg|one_leg.*peg_in_hole"):
        make_expert("round_table")


@pytest.mark.parametrize("seed", [0, 1])
def test_expert_inserts_the_peg_on_so100(seed):
    env, expert, episode = _run("peg_in_hole", "so100", seed)
    assert episode.success, episode.metadata
    actions = np.array([f.action for f in episode.frames])
    real = env.robot.real_ranges
    assert np.all(actions >= real[:, 0] - 1e-9) and np.all(actions <= real[:, 1] + 1e-9)
    assert 0.0 < expert.planning_time < 30.0


def test_expert_is_reproducible_under_a_seed_and_noise_changes_the_motion():
    _, _, a = _run("peg_in_hole", "so100", 0)
    _, _, b = _run("peg_in_hole", "so100", 0)
    first = np.array([f.action for f in a.frames[:120]])
    assert np.allclose(first, np.array([f.action for f in b.frames[:120]]))
    _, _, c = _run("peg_in_hole", "so100", 0, noise=0.05)
    assert len(c.frames) != len(a.frames) or not np.allclose(first, [f.action for f in c.frames[:120]])


@pytest.mark.slow
@pytest.mark.parametrize("task", ["peg_in_hole", "one_leg"])
@pytest.mark.parametrize("robot", ["so100", "so101", "koch", "panda"])
def test_expert_success_rate_per_robot_and_task(task, robot):
    env = JuicerAssemblyEnv(task=task, robot=robot, obs_type="state")
    expert = make_expert(task)
    wins = []
    for seed in range(5):
        try:
            wins.append(
                record_episode(
                    env, expert, seed=seed, max_steps=int(env.task_impl.episode_seconds * 30)
                ).success
            )
        except PlanningFailed:
            wins.append(False)
    assert np.mean(wins) >= 0.8, f"{task}/{robot}: {wins}"
