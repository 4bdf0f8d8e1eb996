import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.envs.state_api import check_inside, check_on_top_of
from lerobot_juicer.envs.tasks.tabletop import domains
from lerobot_juicer.envs.tasks.tabletop.base import source_point
from lerobot_juicer.envs.tasks.tabletop.catapult import BLOCK_HALF, BOXES, CATAPULT_AT, NOT_FIRED

TASKS = [f"catapult_{box}" for box in BOXES]
# Where along the arm (ScalingUp metres from the pivot to the block's centre) a block lands in each
# box on every arm: the middle of the window `landing_table` finds.
AIM = {"closest": 0.11, "middle": 0.155, "furthest": 0.245}


def make(task="catapult_middle", robot="so100", **kw):
    return JuicerEnv(task=task, robot=robot, obs_type="state", **kw)


def hinge(env) -> float:
    return float(env.data.joint("part/catapult/catapult_hinge").qpos[0])


def latched(env) -> bool:
    return bool(env.data.eq_active[env.model.equality("part/catapult/trigger").id])


def block_on_arm(env, r: float) -> None:
    """The block resting on the latched arm, `r` (ScalingUp metres) out from the pivot."""
    s = env.task_impl.scale
    adr = env.model.joint("part/yellow_block").qposadr[0]
    arm_top = CATAPULT_AT[2] + 0.015 + BLOCK_HALF
    env.data.qpos[adr : adr + 3] = source_point((CATAPULT_AT[0], CATAPULT_AT[1] + r, arm_top + 0.0005), s)
    env.data.qpos[adr + 3 : adr + 7] = [1, 0, 0, 0]
    mujoco.mj_forward(env.model, env.data)


def swing_clear(env) -> np.ndarray:
    """Turn the arm's base to its limit (away from the throw) and hold there; returns the action."""
    q = env.joint_positions()
    q[0] = env.robot.real_ranges[0, 1]
    sim = env.robot.to_sim(q)
    env.data.qpos[env._qadr] = sim
    env.data.ctrl[env._act] = sim
    mujoco.mj_forward(env.model, env.data)
    return q


def push_button(env, on: bool) -> None:
    """A downward push on the button's cap (a finger pressing it), or none."""
    s = env.task_impl.scale
    env.data.xfrc_applied[env.model.body("part/catapult/button").id, 2] = -2.0 * s**3 if on else 0.0


def shoot(env, r: float, seconds: float = 3.0) -> None:
    block_on_arm(env, r)
    hold = swing_clear(env)
    for _ in range(5):
        env.step(hold)
    push_button(env, True)
    while latched(env):
        env.step(hold)
    push_button(env, False)
    for _ in range(int(seconds * env.options.fps)):
        env.step(hold)


def test_the_domain_has_the_three_tasks_with_scalingup_strings():
    assert domains()["catapult"] == TASKS
    env = make("catapult_furthest")
    assert env.task_description == (
        "move the block onto the catapult arm, then press the button to shoot the block into the furthest box"
    )
    assert env.task_impl.episode_seconds == 60.0


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("task", TASKS)
def test_every_task_and_robot_holds_still_latched(task, robot):
    env = make(task, robot)
    env.reset(seed=0)
    start = env.data.body("part/yellow_block").xpos.copy()
    for _ in range(env.options.fps):
        _, _, terminated, _, info = env.step(env.joint_positions())
    assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
    assert not terminated and not info["is_success"]
    assert np.linalg.norm(env.data.body("part/yellow_block").xpos - start) < 0.002
    assert latched(env) and hinge(env) < 0.002  # the weld holds the sprung arm down
    button = env.model.joint("part/catapult/button_slider")
    assert abs(env.data.qpos[button.qposadr[0]]) < 0.1 * button.range[1]  # up, against gravity


@pytest.mark.parametrize("randomness", ["low", "med", "high"])
def test_the_block_starts_on_the_table_clear_of_the_catapult(randomness):
    env = make(randomness=randomness)
    starts = set()
    for seed in range(6):
        env.reset(seed=seed)
        state = env.state()
        assert check_on_top_of(state, "yellow block", "table")
        assert not any(c.other_object == "catapult" for c in state.link("yellow block").contacts)
        starts.add(tuple(env.data.body("part/yellow_block").xpos.round(6)))
    assert (len(starts) == 1) == (randomness == "low")  # ScalingUp's start is fixed


@pytest.mark.parametrize("task", TASKS)
def test_success_only_with_the_block_in_the_named_box(task):
    env = make(task)
    env.reset(seed=0)
    assert not env.info()["is_success"]
    s, adr = env.task_impl.scale, env.model.joint("part/yellow_block").qposadr[0]
    for box, y in BOXES.items():
        env.reset(seed=0)
        env.data.qpos[adr : adr + 3] = source_point((0.5, y, 0.09 + BLOCK_HALF + 0.002), s)
        mujoco.mj_forward(env.model, env.data)
        for _ in range(10):
            env.step(env.joint_positions())
        assert env.info()["is_success"] == (task == f"catapult_{box}"), box


def test_pressing_the_button_releases_the_latch_and_throws_toward_the_boxes():
    env = make()
    env.reset(seed=0)
    block_on_arm(env, AIM["middle"])
    hold = swing_clear(env)
    env.step(hold)
    assert latched(env) and env.task_impl.fired_at == NOT_FIRED
    push_button(env, True)
    for _ in range(10):
        env.step(hold)
        if not latched(env):
            break
    assert not latched(env) and env.task_impl.fired_at > 0.0
    button = env.model.joint("part/catapult/button_slider")
    assert env.data.qpos[button.qposadr[0]] > 0.8 * button.range[1]
    push_button(env, False)
    velocity = []
    for _ in range(6):
        env.step(hold)
        velocity.append(env.data.joint("part/yellow_block").qvel[1])
    assert hinge(env) > 0.9  # swung up to its stop
    assert min(velocity) < -0.5 * env.task_impl.scale**0.5  # flying toward -y


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_where_the_block_sits_on_the_arm_picks_the_box(robot):
    """The three tasks differ: a block thrown from each aim point ends in that box and no other."""
    env = make("catapult_closest", robot)
    env.reset(seed=0)
    start = env.get_state()
    landed = {}
    for box, r in AIM.items():
        env.set_state(start)
        shoot(env, r)
        state = env.state()
        landed[box] = [b for b in BOXES if check_inside(state, "yellow block", f"{b} box")]
    assert landed == {box: [box] for box in BOXES}


def test_the_episode_ends_four_seconds_after_a_shot_that_missed():
    env = make("catapult_furthest")
    env.reset(seed=0)
    hold = swing_clear(env)  # the block stays on the table: the shot misses
    push_button(env, True)
    env.step(hold)
    push_button(env, False)
    fired = env.task_impl.fired_at
    assert fired > 0.0
    for _ in range(6 * env.options.fps):
        _, _, terminated, _, info = env.step(hold)
        if terminated:
            break
    assert "fired" in info["failure_reason"] and not info["is_success"]
    assert abs(env.data.time - fired - 4.0) < 1.5 / env.options.fps


@pytest.mark.parametrize("robot", ["so100", "panda"])
def test_carrying_a_grasped_object_past_y0_ends_the_episode(robot):
    env = make("catapult_closest", robot)
    env.reset(seed=0)
    s = env.task_impl.scale
    target = source_point((0.35, -0.1, 0.05 + BLOCK_HALF), s)
    down = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    q = np.append(env.ik.solve(env.data.qpos[env._qadr], target, down), env.robot.sim_ranges[-1, 1])
    env.data.qpos[env._qadr] = q
    env.data.ctrl[env._act] = q
    env._mirror_gripper()
    adr = env.model.joint("part/yellow_block").qposadr[0]
    env.data.qpos[adr : adr + 3] = target
    mujoco.mj_forward(env.model, env.data)
    assert np.linalg.norm(env.ee_pose()[:3] - target) < 0.005
    action = env.robot.to_real(q)
    _, _, terminated, _, _ = env.step(action)
    assert not terminated  # open: nothing grasped
    action[-1] = 0.0
    for _ in range(15):
        _, _, terminated, _, info = env.step(action)
        if terminated:
            break
    assert terminated and "carried" in info["failure_reason"]


def test_replay_after_set_state_is_bit_identical_through_the_shot():
    env = make()
    env.reset(seed=3)
    block_on_arm(env, AIM["middle"])
    hold = swing_clear(env)
    for _ in range(10):
        env.step(hold)
    saved = env.get_state()
    assert latched(env)

    def run():
        push_button(env, True)
        qpos = []
        for i in range(30):
            if i == 5:
                push_button(env, False)
            env.step(hold)
            qpos.append(env.data.qpos.copy())
        return np.array(qpos), env.task_impl.fired_at, latched(env)

    first = run()
    after = env.get_state()
    assert not first[2] and first[1] > 0.0  # fired during the run
    env.set_state(saved)
    assert latched(env) and env.task_impl.fired_at == NOT_FIRED  # the latch is re-armed with the state
    second = run()
    assert np.array_equal(first[0], second[0]) and first[1:] == second[1:]
    env.set_state(after)  # and a fired state stays fired
    assert not latched(env) and env.task_impl.fired_at == first[1]


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_the_block_button_and_arm_are_reachable_and_the_block_fits_the_jaw(robot, jaw_opening):
    env = make("catapult_middle", robot)
    env.reset(seed=0)
    s = env.task_impl.scale
    assert 2 * BLOCK_HALF * s < jaw_opening(env)
    q0 = env.data.qpos[env._qadr]
    block = env.data.body("part/yellow_block").xpos.copy()
    button = env.data.body("part/catapult/button").xpos + [0, 0, 0.036 * s]  # the cap's top
    targets = {"block": block, "block pre-grasp": block + [0, 0, 0.1 * s], "button": button}
    for box, r in AIM.items():
        targets[f"arm, {box}"] = source_point(
            (CATAPULT_AT[0], CATAPULT_AT[1] + r, 0.08 + BLOCK_HALF + 0.005), s
        )
    for name, p in targets.items():
        radial = p[:2] / np.linalg.norm(p[:2])
        down = np.column_stack([[-radial[1], radial[0], 0.0], [radial[0], radial[1], 0.0], [0.0, 0.0, -1.0]])
        position, _ = env.ik.forward(np.append(env.ik.solve(q0, p, down), 0.0))
        assert np.linalg.norm(position - p) < 0.005, (name, np.linalg.norm(position - p))


def test_catapult_tasks_take_no_options():
    with pytest.raises(ValueError, match="takes options none"):
        make(task_options={"toy_split": "train"})
