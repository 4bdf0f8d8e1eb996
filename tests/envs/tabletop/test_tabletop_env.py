"""`--env.type=juicer_tabletop` as LeRobot uses it: domains → one vector env per task, instructions,
rewards that say something, exact replay, and the env core shared with the assembly world."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig, JuicerTabletopEnvConfig
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.tasks import get_task_class
from lerobot_juicer.envs.tasks.tabletop import domains

SCALINGUP_DOMAINS = ("balance", "catapult", "transport", "mailbox", "drawer")


def test_unknown_domain_lists_the_domains_and_tasks():
    with pytest.raises(
        ValueError,
        match="unknown tabletop domain or task 'kitchen'; choose from: balance.* or a task: .*drawer_crayon_box_top",
    ):
        JuicerTabletopEnvConfig(task="kitchen")


def test_task_names_mix_domains_and_single_tasks_each_once_in_order():
    cfg = JuicerTabletopEnvConfig(task="drawer_crayon_box_top, balance,drawer", obs_type="pixels_agent_pos")
    drawer = domains()["drawer"]
    assert cfg.task_names() == [
        "drawer_crayon_box_top",
        "balance",
        *[t for t in drawer if t != "drawer_crayon_box_top"],
    ]
    assert JuicerTabletopEnvConfig(task="mailbox", obs_type="state").task_names() == ["mailbox"]


def test_unknown_toy_split_lists_the_splits():
    with pytest.raises(ValueError, match="unknown toy_split 'val'; choose one of: train, test"):
        JuicerTabletopEnvConfig(task="balance", toy_split="val")


def test_assembly_config_refuses_a_tabletop_task():
    with pytest.raises(ValueError, match="unknown task 'balance'; choose one of: one_leg, lamp, peg_in_hole"):
        JuicerAssemblyEnvConfig(task="balance")


def test_each_registered_domain_is_one_of_scalingups():
    assert set(domains()) <= set(SCALINGUP_DOMAINS)
    for domain, tasks in domains().items():
        assert tasks and all(get_task_class(t).domain == domain for t in tasks)


@pytest.mark.parametrize("domain", list(domains()))
def test_create_envs_gives_one_vector_env_per_task_with_its_instruction(domain):
    """One domain at a time: with obs_type=state a list of domains whose environment states differ in
    size is refused (see the next test)."""
    cfg = JuicerTabletopEnvConfig(task=domain, obs_type="state")
    envs = cfg.create_envs(n_envs=2)
    try:
        assert list(envs) == [domain]
        by_index = envs[domain]
        assert sorted(by_index) == list(range(len(domains()[domain])))
        for index, vec in by_index.items():
            task = domains()[domain][index]
            assert vec.num_envs == 2
            assert vec.call("task_description") == (get_task_class(task).instruction,) * 2
            assert vec.call("_max_episode_steps")[0] == cfg.max_steps_of(task)
    finally:
        for vec in envs[domain].values():
            vec.close()


def test_instruction_shift_describes_each_task_by_the_next_ones_instruction():
    tasks = domains()["catapult"]
    cfg = JuicerTabletopEnvConfig(task="catapult", obs_type="state", instruction_shift=1)
    envs = cfg.create_envs(n_envs=1)["catapult"]
    try:
        for index, vec in envs.items():
            described_as = tasks[(index + 1) % len(tasks)]
            assert vec.call("task_description") == (get_task_class(described_as).instruction,)
            assert vec.call("task") == (tasks[index],)  # the success check stays the task's own
    finally:
        for vec in envs.values():
            vec.close()


def test_instruction_shift_is_refused_where_it_relabels_nothing_or_would_mislabel_data():
    with pytest.raises(ValueError, match="describes each of the 3 tasks .* by its own instruction"):
        JuicerTabletopEnvConfig(task="catapult", obs_type="state", instruction_shift=3)
    with pytest.raises(ValueError, match="of the 1 tasks .*several tasks"):
        JuicerTabletopEnvConfig(task="balance", obs_type="state", instruction_shift=1)
    shifted = JuicerTabletopEnvConfig(task="catapult", obs_type="state", instruction_shift=2)
    with pytest.raises(ValueError, match="for lerobot-eval only"):
        shifted.generation_kwargs("catapult_closest")


def test_domains_with_different_environment_states_are_refused_together_in_state_mode():
    with pytest.raises(ValueError, match=r"run tasks that share their objects \(one domain\)"):
        JuicerTabletopEnvConfig(task="balance,mailbox", obs_type="state")
    assert (
        JuicerTabletopEnvConfig(task="balance,mailbox", obs_type="pixels_agent_pos").task_names()[-1]
        == "mailbox"
    )


def _settled(task: str, robot: str = "so100", seed: int = 0) -> JuicerEnv:
    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    env.reset(seed=seed)
    return env


def test_replay_after_set_state_is_bit_identical():
    env = _settled("balance")
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    actions = [env.joint_positions() + rng.normal(0, 3, env.action_space.shape) for _ in range(40)]
    actions = [np.clip(a, low, high) for a in actions]
    for a in actions[:20]:
        env.step(a)
    saved = env.get_state()
    first = [env.step(a)[0]["environment_state"] for a in actions[20:]]
    env.set_state(saved)
    second = [env.step(a)[0]["environment_state"] for a in actions[20:]]
    np.testing.assert_array_equal(np.array(first), np.array(second))


def test_balance_reward_and_success_follow_the_bus_on_the_block():
    import mujoco

    env = _settled("balance")
    assert env.info()["is_success"] is False
    top = env.data.body("part/red_block").xpos.copy()
    block_half = env.model.geom_size[env.model.body("part/red_block").geomadr[0]][2]
    bus = env.model.body("part/school_bus_toy")
    bus_half = env.model.geom_size[bus.geomadr[0]][2]
    adr = env.model.joint("part/school_bus_toy").qposadr[0]
    env.data.qpos[adr : adr + 3] = top + [0, 0, block_half + bus_half + 1e-4]
    env.data.qpos[adr + 3 : adr + 7] = [1, 0, 0, 0]
    env.data.qvel[:] = 0
    mujoco.mj_forward(env.model, env.data)
    for _ in range(15):  # half a second: the bus comes to rest on the block
        _, reward, *_ = env.step(env.joint_positions())
    info = env.info()
    assert info["is_success"] and info["conditions_met"] == info["n_conditions"] == 1
    assert reward == 1.0


def test_an_object_on_the_floor_ends_the_episode():
    import mujoco

    env = _settled("balance")
    adr = env.model.joint("part/school_bus_toy").qposadr[0]
    env.data.qpos[adr : adr + 3] = [0.0, 2.0, -0.2]  # beyond the table's edge, below its top
    mujoco.mj_forward(env.model, env.data)
    _, reward, terminated, _, info = env.step(env.joint_positions())
    assert terminated and reward == 0.0 and not info["is_success"]
    assert info["failure_reason"] == "the school bus toy fell off the table"


def test_environment_state_names_match_the_observation():
    cfg = JuicerTabletopEnvConfig(task="balance", obs_type="state")
    env = _settled("balance")
    obs = env.step(env.joint_positions())[0]
    names = cfg.dataset_features()["observation.environment_state"]["names"]
    assert obs["environment_state"].shape == (len(names),) == cfg.features["environment_state"].shape


def test_scene_tree_lists_objects_and_parts():
    env = _settled("balance")
    assert env.scene_tree() == "- table\n- red block\n- school bus toy"


def test_randomize_camera_draws_scalingups_ranges_around_the_nominal_view():
    from lerobot_juicer.envs.robot_catalog import get_robot
    from lerobot_juicer.envs.tasks.tabletop import layout_scale

    cfg = JuicerTabletopEnvConfig(task="balance", obs_type="state", randomize_camera=True)
    env = JuicerEnv(**cfg.sim_kwargs())
    cam = env.model.camera("front").id
    nominal = JuicerEnv(task="balance", obs_type="state").model.cam_pos[cam].copy()
    draws = []
    for seed in range(6):  # repeated resets must not drift: every draw is around the nominal pose
        env.reset(seed=seed)
        draws.append((env.model.cam_pos[cam] - nominal, float(env.model.cam_fovy[cam])))
    bound = np.array([0.1, 0.2, 0.1]) * layout_scale(get_robot("so100"))
    assert all(np.all(np.abs(offset) <= bound + 1e-12) for offset, _ in draws)
    assert np.abs(np.array([o for o, _ in draws])).max(axis=0).min() > 0.2 * bound.min()
    assert all(35.0 <= fovy <= 50.0 for _, fovy in draws) and len({f for _, f in draws}) == 6
