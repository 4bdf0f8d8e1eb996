import mujoco
import numpy as np
import pytest
from tabletop_reach import ik_seeds, jaw_width, make_reach_ik, pitched, radial_candidates, reach_grasp

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.envs.state_api import check_closed, check_inside, check_opened
from lerobot_juicer.envs.tasks import get_task_class
from lerobot_juicer.envs.tasks.base import PART_PREFIX
from lerobot_juicer.envs.tasks.tabletop import domains
from lerobot_juicer.envs.tasks.tabletop import drawer as dr
from lerobot_juicer.envs.tasks.tabletop.base import layout_scale
from lerobot_juicer.testing.tabletop_states import DRAWER_FLOOR, LYING

TASKS = domains()["drawer"]
LEVELS = list(dr.DRAWERS)


def make(task="drawer_crayon_box_top", robot="so100"):
    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    env.reset(seed=0)
    return env


def hold(env, seconds: float):
    for _ in range(int(round(seconds * env.options.fps))):
        env.step(env.joint_positions())


def slide(env, level):
    return env.model.joint(f"{PART_PREFIX}drawer/{level}_drawer_slide")


def place(env, name, position, quat):
    joint = env.model.joint(PART_PREFIX + name)
    env.data.qpos[joint.qposadr[0] : joint.qposadr[0] + 7] = [*position, *quat]
    env.data.qvel[joint.dofadr[0] : joint.dofadr[0] + 6] = 0.0


def put_in_open_drawer_and_close(env, name, level):
    """Open the drawer fully, lay the object on its floor, let it settle, then shut the drawer carrying
    the object along (both moved through qpos)."""
    s = layout_scale(env.robot)
    joint = slide(env, level)
    open_q = joint.range[1]
    env.data.qpos[joint.qposadr[0]] = open_q
    mujoco.mj_forward(env.model, env.data)
    body = env.data.body(f"{PART_PREFIX}drawer/{level}_drawer")
    rotation = body.xmat.reshape(3, 3)
    quat_local, half = LYING[name]
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, body.xquat, quat_local)
    place(env, name, body.xpos + rotation @ (s * np.array([0.0, 0.0, DRAWER_FLOOR + half + 0.002])), quat)
    mujoco.mj_forward(env.model, env.data)
    hold(env, 0.5)
    assert check_inside(env.state(), name, f"{level} drawer") and check_opened(env.state(), f"{level} drawer")
    adr = env.model.joint(PART_PREFIX + name).qposadr[0]
    env.data.qpos[adr : adr + 3] -= rotation[:, 0] * env.data.qpos[joint.qposadr[0]]
    env.data.qpos[joint.qposadr[0]] = 0.0
    mujoco.mj_forward(env.model, env.data)
    hold(env, 0.3)


@pytest.mark.parametrize("task", TASKS)
def test_every_drawer_task_holds_still_for_a_second_without_warnings(task):
    env = make(task)
    cls = get_task_class(task)
    assert env.task_description == f"move the {cls.target.replace('_', ' ')} into the {cls.drawer} drawer"
    assert env.task_impl.conditions(env.state()) == [False, True]  # on the table, drawer shut
    start = {name: pos.copy() for name, (pos, _) in env.part_poses().items()}
    hold(env, 1.0)
    assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
    assert env.failure is None and not env.info()["is_success"]
    for name, (pos, _) in env.part_poses().items():
        assert np.linalg.norm(pos - start[name]) < 2e-3, name
    assert all(abs(env.data.qpos[slide(env, level).qposadr[0]]) < 1e-4 for level in LEVELS)


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_cabinet_and_objects_hold_still_for_every_robot(robot):
    env = make(robot=robot)
    start = {name: pos.copy() for name, (pos, _) in env.part_poses().items()}
    hold(env, 1.0)
    assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
    for name, (pos, _) in env.part_poses().items():
        assert np.linalg.norm(pos - start[name]) < 2e-3, name


@pytest.mark.parametrize("task", TASKS)
def test_each_object_in_each_shut_drawer_succeeds(task):
    env = make(task)
    cls = get_task_class(task)
    put_in_open_drawer_and_close(env, cls.target, cls.drawer)
    assert env.task_impl.conditions(env.state()) == [True, True]
    assert env.info()["is_success"]


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("level", LEVELS)
def test_every_drawer_of_every_robot_holds_a_shut_in_object(level, robot):
    """The tallest lying object (the pencil case) rides in and out with each drawer of each layout."""
    env = make(f"drawer_purple_pencilcase_{level}", robot)
    put_in_open_drawer_and_close(env, "purple_pencilcase", level)
    assert env.info()["is_success"]
    assert all(w.number == 0 for w in env.data.warning)
    others = [other for other in LEVELS if other != level]
    assert not any(check_inside(env.state(), "purple pencilcase", f"{o} drawer") for o in others)


def test_object_on_the_cabinet_or_in_an_open_drawer_fails():
    env = make("drawer_crayon_box_top")
    s = layout_scale(env.robot)
    cabinet = env.data.body(PART_PREFIX + "drawer")
    top = cabinet.xpos + s * np.array([0.0, 0.0, 0.432 + 0.041 + 0.002])
    place(env, "crayon_box", top, cabinet.xquat)
    mujoco.mj_forward(env.model, env.data)
    hold(env, 0.5)
    state = env.state()
    assert not any(check_inside(state, "crayon box", f"{level} drawer") for level in LEVELS)
    assert not env.info()["is_success"]
    env.reset(seed=0)
    put_in_open_drawer_and_close(env, "crayon_box", "top")
    env.data.qpos[slide(env, "top").qposadr[0]] = 0.5 * slide(env, "top").range[1]  # half open again
    mujoco.mj_forward(env.model, env.data)
    assert env.task_impl.conditions(env.state()) == [True, False]


def test_handles_resolve_to_their_drawers_slides_through_the_env_state():
    env = make()
    for level in LEVELS:
        joint = slide(env, level)
        assert env.state().joint(f"{level} drawer handle").name == f"{level} drawer slide"
        assert check_closed(env.state(), f"{level} drawer handle")
        env.data.qpos[joint.qposadr[0]] = joint.range[1]
        mujoco.mj_forward(env.model, env.data)
        assert check_opened(env.state(), f"{level} drawer handle")
        assert env.state().joint(f"{level} drawer handle").value == pytest.approx(joint.range[1])
    assert env.state().joint("drawer").name == "bottom drawer slide"  # the cabinet's first jointed link


def test_slides_scale_with_the_layout():
    env = make(robot="koch")
    s = layout_scale(env.robot)
    joint = slide(env, "middle")
    assert joint.range.tolist() == pytest.approx([0.0, 0.24 * s])
    assert env.model.dof_damping[joint.dofadr[0]] == pytest.approx(50.0 * s**2)
    assert env.model.dof_frictionloss[joint.dofadr[0]] == pytest.approx(1.0 * s**3)
    assert env.model.body_subtreemass[env.model.body(PART_PREFIX + "horse_toy").id] == pytest.approx(
        0.12 * s**3
    )


def test_objects_are_dealt_to_the_four_start_areas_in_a_random_order():
    env = JuicerEnv(task="drawer_horse_toy_middle", robot="so101", obs_type="state")
    s = layout_scale(env.robot)
    orders = set()
    for seed in range(6):
        env.reset(seed=seed)
        areas = []
        for name in dr.OBJECTS:
            x, y, _ = env.data.body(PART_PREFIX + name).xpos / s
            assert dr.LOCATION_X[0] - 1e-3 <= x <= dr.LOCATION_X[1] + 1e-3
            area = int(np.argmin([abs(y - c) for c in dr.LOCATION_Y]))
            assert abs(y - dr.LOCATION_Y[area]) <= dr.LOCATION_SPREAD + 1e-3
            areas.append(area)
        assert sorted(areas) == [0, 1, 2, 3]
        orders.add(tuple(areas))
    assert len(orders) > 1


def _handle_candidates(env):
    into = -env.data.body(PART_PREFIX + "drawer").xmat.reshape(3, 3)[:, 0]  # toward the cabinet
    return [(f"pitch {p}", pitched(into, p), (0.0, 0.0, 1.0)) for p in (0, 20, 40)]


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_handles_shut_and_open_and_open_drawers_are_reachable(robot):
    """A front grasp of each handle (pre-grasp in front of it) with the drawer shut, half and fully open,
    and a place pose over each open drawer's floor."""
    env = make(robot=robot)
    s = layout_scale(env.robot)
    ik, seeds = make_reach_ik(env), ik_seeds(env)
    handles = _handle_candidates(env)
    for level in LEVELS:
        joint = slide(env, level)
        for q in np.linspace(*joint.range, 3):  # shut, half open, fully open: the pull's path
            env.data.qpos[joint.qposadr[0]] = q
            mujoco.mj_forward(env.model, env.data)
            handle = env.data.body(f"{PART_PREFIX}drawer/{level}_drawer_handle").xpos
            assert reach_grasp(env, ik, seeds, handle, handles, s) is not None, (level, q)
        drawer = env.data.body(f"{PART_PREFIX}drawer/{level}_drawer")
        over_floor = drawer.xpos + s * np.array([0.0, 0.0, DRAWER_FLOOR + 0.08])
        assert reach_grasp(env, ik, seeds, over_floor, radial_candidates(over_floor, (50, 70, 90)), s), level
        env.data.qpos[joint.qposadr[0]] = 0.0
    far = env.data.body(PART_PREFIX + "drawer").xpos * 3.0  # the check can fail: three times as far
    assert reach_grasp(env, ik, seeds[:2], far, handles[:1], s) is None


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_every_object_fits_the_open_hand(robot):
    s = layout_scale(ROBOTS[robot])
    widest = jaw_width(ROBOTS[robot])
    for name, shape in dr.OBJECTS.items():
        assert shape.grasp_width * s < widest, (name, shape.grasp_width * s, widest)


def test_unknown_drawer_task_lists_the_choices():
    with pytest.raises(ValueError, match="drawer_crayon_box_top"):
        get_task_class("drawer_sock_top")
    with pytest.raises(ValueError, match="takes options none"):
        JuicerEnv(
            task="drawer_crayon_box_top", robot="so100", obs_type="state", task_options={"drawer": "left"}
        )
