import logging

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lerobot_juicer.envs  # noqa: F401  (registers the gym ids)
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.registration import gym_id, register_gym_envs
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.envs.tasks import TASKS, get_task_class, tasks_of
from lerobot_juicer.envs.tasks.assembly import Symmetry
from lerobot_juicer.envs.tasks.base import PART_PREFIX
from lerobot_juicer.envs.tasks.tabletop import domains
from lerobot_juicer.testing.assembly_states import put_at_assembled_pose

SMALL = (64, 64)


def make(task="peg_in_hole", robot="so100", **kw):
    kw.setdefault("image_size", SMALL)
    return JuicerEnv(task=task, robot=robot, **kw)


# Every assembly task and one task per tabletop domain (a domain's tasks share one class and scene).
CHECKED_TASKS = tasks_of("assembly") + [tasks[0] for tasks in domains().values()]


def test_every_registered_task_has_a_gym_id():
    assert set(register_gym_envs()) == {gym_id(get_task_class(t).gym_name) for t in TASKS}


@pytest.mark.parametrize("env_id", [gym_id(get_task_class(t).gym_name) for t in CHECKED_TASKS])
def test_check_env_on_every_registered_id(env_id):
    env = gym.make(env_id, image_size=SMALL, disable_env_checker=True)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("task", tasks_of("assembly"))
def test_every_robot_and_task_simulates_one_second_warning_free(task, robot):
    env = make(task, robot, obs_type="state")
    obs, _ = env.reset(seed=0)
    for _ in range(env.options.fps):
        obs, _, terminated, _, info = env.step(obs["agent_pos"])  # hold the current pose
    assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
    assert not terminated and "failure_reason" not in info
    # Parts rest on the table: nothing fell through or flew off.
    for name, (pos, _) in env.part_poses().items():
        assert 0.0 <= pos[2] < 0.1, (name, pos)


@pytest.mark.parametrize("randomness", ["low", "med", "high"])
@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("task", tasks_of("assembly"))
def test_the_part_to_pick_starts_clear_of_the_others(task, robot, randomness):
    """Room for a finger beside it; a part spawned inside another is thrown off at the first step (the
    Koch's leg was, at every reset, when the layout scaled with the arm and the tabletop did not)."""
    env = make(task, robot, obs_type="state", randomness=randomness)
    m = env.model
    geoms = {
        name: [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(f"{PART_PREFIX}{name}").id]
        for name in env.part_poses()
    }
    fromto = np.zeros(6)
    for seed in range(8):
        env.reset(seed=seed)
        for child in {a.child for a in env.task_impl.assemblies}:
            for other in set(geoms) - {child}:
                gap = min(
                    mujoco.mj_geomDistance(m, env.data, i, j, 0.05, fromto)
                    for i in geoms[child]
                    for j in geoms[other]
                )
                assert gap > 0.008, (seed, child, other, gap)
    env.close()


def test_state_round_trip_replays_bit_for_bit():
    env = make("one_leg", obs_type="state")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    home = env.joint_positions()
    for _ in range(5):
        env.step(home + rng.normal(0, 3, home.shape))
    saved = env.get_state()
    actions = [home + rng.normal(0, 5, home.shape) for _ in range(20)]
    first = [env.step(a)[0]["environment_state"] for a in actions]
    first_state = env.get_state()
    env.reset(seed=99)  # somewhere else entirely
    env.set_state(saved)
    second = [env.step(a)[0]["environment_state"] for a in actions]
    np.testing.assert_array_equal(np.array(first), np.array(second))
    np.testing.assert_array_equal(first_state, env.get_state())


def test_set_state_rejects_a_state_of_the_wrong_size():
    env = make(obs_type="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="expects"):
        env.set_state(np.zeros(3))


def test_render_state_shows_the_stored_state_and_leaves_the_sim_alone():
    env = make()
    obs, _ = env.reset(seed=1)
    stored = env.get_state()
    env.step(obs["agent_pos"] + np.array([30, 0, 0, 0, 0, 0]))
    now = env.get_state()
    images = env.render_state(stored)
    np.testing.assert_array_equal(images["front"], obs["pixels"]["front"])
    np.testing.assert_array_equal(images["wrist"], obs["pixels"]["wrist"])
    np.testing.assert_array_equal(env.get_state(), now)


def test_seeded_resets_reproduce_and_differ_across_seeds():
    env = make("one_leg", randomness="high", obs_type="state")
    a = env.reset(seed=7)[0]["environment_state"]
    b = env.reset(seed=7)[0]["environment_state"]
    c = env.reset(seed=8)[0]["environment_state"]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


@pytest.mark.parametrize("task", tasks_of("assembly"))
def test_success_detector_true_when_assembled_false_when_displaced_or_rotated(task):
    """Every other assembly in place first, in order (a parent before what goes onto it): the task is
    solved exactly when the last one is too."""
    env = make(task, obs_type="state")
    env.reset(seed=0)
    *others, assembly = env.task_impl.assemblies
    for other in others:
        assert not put_at_assembled_pose(env, other)["is_success"]
    assert put_at_assembled_pose(env, assembly)["is_success"]
    assert put_at_assembled_pose(env, assembly)["parts_assembled"] == 1 + len(others)
    assert put_at_assembled_pose(env, assembly, offset=(0.004, 0, 0))["is_success"]  # within 5 mm
    for offset in [(0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)]:
        assert not put_at_assembled_pose(env, assembly, offset=offset)["is_success"], offset
    if assembly.symmetry is Symmetry.ANY:  # position only, as FurnitureSim's lamp hood
        assert put_at_assembled_pose(env, assembly, rot_about_x_deg=30)["is_success"]
    else:
        assert not put_at_assembled_pose(env, assembly, rot_about_x_deg=30)["is_success"]
        assert put_at_assembled_pose(env, assembly, rot_about_x_deg=10)["is_success"]  # cos 10° > 0.94


def test_unmet_names_the_failing_condition_with_its_measure():
    env = make(obs_type="state")
    env.reset(seed=0)
    assembly = env.task_impl.assemblies[0]
    put_at_assembled_pose(env, assembly)
    assert env.task_impl.unmet(env) == []
    put_at_assembled_pose(env, assembly, offset=(0.03, 0.04, 0))
    assert env.task_impl.unmet(env) == [
        "peg not in place on hole_block: 5.0 cm from its assembled position (tolerance 5 mm per axis)"
    ]
    put_at_assembled_pose(env, assembly, rot_about_x_deg=30)
    assert env.task_impl.unmet(env)[0].startswith("peg in place on hole_block but turned 30 deg")
    put_at_assembled_pose(env, assembly)
    _close_jaws_on_the_peg(env)
    assert env.task_impl.unmet(env) == [
        "peg in place on hole_block but still touched by the robot (not released)"
    ]


def _close_jaws_on_the_peg(env) -> None:
    """Arm joints (IK) that put the open jaws around the peg's top, then the jaws squeezed shut on it."""
    from lerobot_juicer.datagen.experts.peg_waypoints import GRASP_ROTATION
    from lerobot_juicer.envs.tasks.peg_in_hole import PEG_HALF

    peg = env.part_poses()["peg"][0]
    q = env.data.qpos[env._qadr].copy()
    target = peg + [0.0, env.robot.gripper.closed_gap / 2 - PEG_HALF[0], PEG_HALF[2] - 0.012]
    q[:-1] = env.ik.solve(q, target, GRASP_ROTATION)
    q[-1] = env.robot.to_sim(np.zeros(len(q)))[-1]  # gripper command 0: shut, narrower than the peg
    env.data.qpos[env._qadr] = q
    mujoco.mj_forward(env.model, env.data)


def test_a_part_in_place_counts_only_once_released_and_at_rest():
    from lerobot_juicer.envs.tasks.assembly import at_rest, in_place, touches

    env = make(obs_type="state")
    env.reset(seed=0)
    assembly = env.task_impl.assemblies[0]
    home = env.data.qpos[env._qadr].copy()
    assert put_at_assembled_pose(env, assembly)["is_success"]  # in place, the hand far away, still

    _close_jaws_on_the_peg(env)
    assert in_place(env.model, env.data, assembly) and at_rest(env.model, env.data, assembly)
    assert touches(env.model, env.data, "peg", env.robot_geoms)
    info = env.info()
    assert not info["is_success"] and info["parts_assembled"] == 0  # in place but held

    env.data.qpos[env._qadr] = home  # let go: the hand back home
    mujoco.mj_forward(env.model, env.data)
    assert not touches(env.model, env.data, "peg", env.robot_geoms)
    assert env.info()["is_success"]

    dof = env.model.joint(PART_PREFIX + "peg").dofadr[0]
    for k, speed in [(0, 0.05), (2, 0.05), (3, 0.5), (5, 0.5)]:  # sliding along x or z, spinning
        env.data.qvel[dof + k] = speed
        mujoco.mj_forward(env.model, env.data)
        assert not env.info()["is_success"], (k, speed)
        env.data.qvel[dof + k] = 0.0
    env.data.qvel[dof : dof + 6] = [0.002, 0, 0, 0, 0, 0.02]  # the jitter of a settled part
    mujoco.mj_forward(env.model, env.data)
    assert env.info()["is_success"]


def test_assembled_peg_stays_assembled_under_physics():
    env = make("peg_in_hole", obs_type="state")
    obs, _ = env.reset(seed=0)
    put_at_assembled_pose(env, env.task_impl.assemblies[0])
    for _ in range(30):
        obs, _, terminated, _, info = env.step(obs["agent_pos"])
    assert info["is_success"] and terminated


def test_bad_actions_are_clipped_with_one_warning(caplog):
    env = make(obs_type="state")
    obs, _ = env.reset(seed=0)
    wild = obs["agent_pos"].copy()
    wild[0], wild[1], wild[2] = np.nan, np.inf, 1e6
    with caplog.at_level(logging.WARNING):
        for _ in range(3):
            obs, _, terminated, _, info = env.step(wild)
    assert sum("clipping" in r.message for r in caplog.records) == 1
    assert np.isfinite(obs["agent_pos"]).all() and not terminated
    ctrl = env.robot.to_real(env.data.ctrl[env._act])
    assert ctrl[2] == pytest.approx(env.action_space.high[2], rel=1e-5)


def test_wrong_action_shape_is_an_error():
    env = make(obs_type="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="expected"):
        env.step(np.zeros(3))


def test_instability_ends_the_episode_with_a_reason():
    env = make(obs_type="state")
    obs, _ = env.reset(seed=0)
    env.data.qvel[:] = 1e12
    obs, _, terminated, _, info = env.step(obs["agent_pos"])
    assert terminated and not info["is_success"]
    assert "unstable" in info["failure_reason"]
    env.reset(seed=0)  # the process and the env keep working
    assert "failure_reason" not in env.step(env.joint_positions())[4]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"task": "two_legs"}, "one_leg"),
        ({"robot": "ur10"}, "so100"),
        ({"action_space": "torque"}, "joint, ee"),
        ({"obs_type": "depth"}, "pixels_agent_pos"),
        ({"randomness": "extreme"}, "low, med, high"),
    ],
)
def test_unknown_names_list_the_choices(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make(**kwargs)


@pytest.mark.parametrize("robot", ["so100", "panda"])
def test_ee_actions_move_the_tcp_to_the_commanded_position(robot):
    env = make(robot=robot, action_space="ee", obs_type="state")
    env.reset(seed=0)
    start = env.ee_pose()
    target = start.copy()
    target[:3] += [0.02, 0.015, -0.02]
    for _ in range(45):
        env.step(target)
    reached = env.ee_pose()[:3]
    assert np.linalg.norm(reached - target[:3]) < 0.005, (reached, target[:3])


def test_domain_randomization_changes_images_reproducibly():
    plain = make()
    randomized = make(domain_randomization={"lighting": True, "colors": True, "camera_jitter": 0.01})
    base = plain.reset(seed=0)[0]["pixels"]["front"]
    a = randomized.reset(seed=0)[0]["pixels"]["front"]
    b = randomized.reset(seed=0)[0]["pixels"]["front"]
    c = randomized.reset(seed=1)[0]["pixels"]["front"]
    np.testing.assert_array_equal(a, b)
    assert np.abs(a.astype(int) - base).mean() > 2
    assert np.abs(a.astype(int) - c).mean() > 1


def test_scene_description_is_a_tree_of_objects_and_assemblies():
    env = make("one_leg", obs_type="state")
    env.reset(seed=0)
    tree = env.scene_description()
    assert tree["instruction"] == env.task_description
    assert {o["name"] for o in tree["objects"]} == {"leg", "tabletop", "fixture"}
    assert tree["assemblies"] == [{"child": "leg", "parent": "tabletop", "assembled": False}]
    assert list(tree["robot"]["joints"]) == env.robot.feature_names


def test_a_list_of_assembly_tasks_gives_lerobot_eval_one_vector_env_per_task_in_order():
    from lerobot.envs.factory import make_env

    from lerobot_juicer.datagen.demos import DemosConfig
    from lerobot_juicer.datagen.harvest.harvest import HarvestConfig
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    cfg = JuicerAssemblyEnvConfig(
        task="lamp, peg_in_hole", obs_type="pixels_agent_pos", observation_height=32, observation_width=32
    )
    envs = make_env(cfg, n_envs=1)
    try:
        assert list(envs) == ["juicer_assembly"] and sorted(envs["juicer_assembly"]) == [0, 1]
        instructions = [get_task_class(t)().description for t in ("lamp", "peg_in_hole")]
        assert instructions[0] != instructions[1]
        for index, task in enumerate(["lamp", "peg_in_hole"]):
            vec = envs["juicer_assembly"][index]
            assert vec.call("task_description") == (instructions[index],)
            assert vec.call("_max_episode_steps")[0] == cfg.max_steps_of(task)
            obs, _ = vec.reset(seed=0)
            assert obs["pixels"]["front"].shape == (1, 32, 32, 3)
    finally:
        for vec in envs["juicer_assembly"].values():
            vec.close()
    # One task's data at a time; the part poses of different tasks do not stack.
    for make_data in (cfg.generation_kwargs, lambda: DemosConfig(env=cfg), lambda: HarvestConfig(env=cfg)):
        with pytest.raises(
            ValueError, match=r"names 2 tasks \(lamp, peg_in_hole\); this command runs one task"
        ):
            make_data()
    with pytest.raises(ValueError, match="environment_state differs between these tasks"):
        JuicerAssemblyEnvConfig(task="lamp,peg_in_hole", obs_type="state")
    with pytest.raises(ValueError, match="names lamp more than once"):
        JuicerAssemblyEnvConfig(task="lamp,lamp")
    with pytest.raises(ValueError, match="unknown task 'lmap'; choose one of: "):
        JuicerAssemblyEnvConfig(task="peg_in_hole,lmap")
