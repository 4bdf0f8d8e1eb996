import mujoco
import numpy as np
import pytest
from tabletop_reach import ik_seeds, jaw_width, make_reach_ik, radial_candidates, reach_grasp

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.envs.state_api import check_activated, check_deactivated
from lerobot_juicer.envs.tasks.base import PART_PREFIX
from lerobot_juicer.envs.tasks.tabletop import mailbox as mb
from lerobot_juicer.envs.tasks.tabletop.base import layout_scale
from lerobot_juicer.envs.tasks.tabletop.objects import scaled_dynamics

LID = PART_PREFIX + "mailbox/mailbox_lid_hinge"
FLAG = PART_PREFIX + "mailbox/flag_hinge"
PACKAGE = PART_PREFIX + "amazon_package"
PITCHES = (90, 70, 50)  # degrees below the horizontal, top-down first


def make(robot="so100", **kw):
    env = JuicerEnv(task="mailbox", robot=robot, obs_type="state", **kw)
    env.reset(seed=0)
    return env


def hold(env, seconds: float):
    for _ in range(int(round(seconds * env.options.fps))):
        env.step(env.joint_positions())


def set_joint(env, name, value):
    env.data.qpos[env.model.joint(name).qposadr[0]] = value
    env.data.qvel[env.model.joint(name).dofadr[0]] = 0.0


def put_package_inside(env):
    """The package standing on the mailbox floor, its 0.13 m width along the mailbox's x axis."""
    s = layout_scale(env.robot)
    adr = env.model.joint(PACKAGE).qposadr[0]
    floor = env.data.body(PART_PREFIX + "mailbox").xpos
    env.data.qpos[adr : adr + 3] = floor + [0.0, 0.0, 0.101 * s]
    env.data.qpos[adr + 3 : adr + 7] = [
        np.cos(-0.2),
        0.0,
        0.0,
        np.sin(-0.2),
    ]  # yaw -0.4 undoes the boxes' 0.4
    env.data.qvel[env.model.joint(PACKAGE).dofadr[0] : env.model.joint(PACKAGE).dofadr[0] + 6] = 0.0


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_mailbox_holds_still_for_a_second_without_warnings(robot):
    env = make(robot)
    start = env.data.body(PACKAGE).xpos.copy()
    assert env.task_impl.conditions(env.state()) == [True, False, False]  # lid shut, package out, flag down
    assert not env.info()["is_success"]
    hold(env, 1.0)
    assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
    assert np.linalg.norm(env.data.body(PACKAGE).xpos - start) < 2e-3
    assert env.data.body(PACKAGE).xmat[8] > 0.999  # still upright
    assert env.failure is None
    state = env.state()
    assert check_deactivated(state, "mailbox") and check_deactivated(state, "mailbox flag")


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_package_in_shut_mailbox_with_flag_up_succeeds_and_each_condition_can_fail(robot):
    env = make(robot)
    put_package_inside(env)
    set_joint(env, LID, 0.0)
    set_joint(env, FLAG, mb.FLAG_RANGE[1])
    mujoco.mj_forward(env.model, env.data)
    hold(env, 0.5)
    assert env.task_impl.conditions(env.state()) == [True, True, True]
    assert env.info()["is_success"]
    solved = env.get_state()
    for joint, value, failed in ((LID, mb.LID_RANGE[1], 0), (FLAG, 0.0, 2)):
        env.set_state(solved)
        set_joint(env, joint, value)
        mujoco.mj_forward(env.model, env.data)
        met = env.task_impl.conditions(env.state())
        assert not met[failed] and sum(met) == 2 and not env.info()["is_success"]
    env.set_state(solved)
    adr = env.model.joint(PACKAGE).qposadr[0]
    env.data.qpos[adr + 1] += 0.3 * layout_scale(env.robot)  # beside the mailbox
    mujoco.mj_forward(env.model, env.data)
    assert env.task_impl.conditions(env.state()) == [True, False, True]


def test_parts_resolve_to_their_hinges_and_the_scene_tree_nests_the_handle():
    env = make()
    state = env.state()
    assert state.joint("mailbox").name == "mailbox lid hinge"
    assert state.joint("mailbox lid handle").name == "mailbox lid hinge"
    assert state.joint("mailbox flag").name == "flag hinge"
    set_joint(env, LID, 1.9)
    mujoco.mj_forward(env.model, env.data)
    assert check_activated(env.state(), "mailbox lid handle")
    assert env.scene_tree().splitlines() == [
        "- table",
        "- mailbox",
        "   + mailbox lid",
        "      + mailbox lid handle",
        "   + mailbox flag",
        "- amazon package",
    ]
    assert env.task_description == "send the package for return"
    assert env.task_impl.environment_state_names()[-2:] == [
        "mailbox/mailbox_lid_hinge.pos",
        "mailbox/flag_hinge.pos",
    ]


def test_lid_and_flag_stay_where_they_are_left():
    """The lid's and handle's weight beat its spring when shut; a raised flag holds up over a 1 s hold."""
    env = make("panda")
    set_joint(env, LID, 0.05)
    set_joint(env, FLAG, mb.FLAG_RANGE[1])
    mujoco.mj_forward(env.model, env.data)
    hold(env, 1.0)
    assert env.data.joint(LID).qpos[0] < 0.05
    assert env.data.joint(FLAG).qpos[0] > 0.8 * mb.FLAG_RANGE[1]


@pytest.mark.parametrize("robot", ["so100", "panda"])
def test_hinge_dynamics_scale_with_the_layout(robot):
    env = make(robot)
    s = layout_scale(env.robot)
    lid = env.model.joint(LID)
    assert lid.range.tolist() == pytest.approx(list(mb.LID_RANGE))
    assert env.model.dof_damping[lid.dofadr[0]] == pytest.approx(5.0 * s**4)
    assert env.model.dof_armature[lid.dofadr[0]] == pytest.approx(0.008 * s**5)
    assert env.model.jnt_stiffness[lid.id] == pytest.approx(0.003 * s**4)
    assert env.model.qpos_spring[lid.qposadr[0]] == pytest.approx(2.0)
    assert env.model.body_subtreemass[env.model.body(PACKAGE).id] == pytest.approx(0.14 * s**3)


def test_package_starts_in_scalingups_range_upright():
    env = JuicerEnv(task="mailbox", robot="koch", obs_type="state")
    s = layout_scale(env.robot)
    for seed in range(4):
        env.reset(seed=seed)
        x, y, z = env.data.body(PACKAGE).xpos / s
        assert mb.PACKAGE_X[0] <= x <= mb.PACKAGE_X[1] and mb.PACKAGE_Y[0] <= y <= mb.PACKAGE_Y[1]
        assert z == pytest.approx(0.10, abs=0.003)  # standing on the table, 0.2 m tall


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_lid_handle_flag_and_mailbox_opening_are_reachable_and_the_package_fits_the_hand(robot):
    """Grasp and pre-grasp poses over the shut lid's handle and the lowered flag's plate, and the tcp of a
    hand holding the package near its top, lowered into the open mailbox and lifted over its walls."""
    env = make(robot)
    s = layout_scale(env.robot)
    ik, seeds = make_reach_ik(env), ik_seeds(env)
    handle_at = env.data.geom_xpos[env.model.body(PART_PREFIX + "mailbox/mailbox_lid_handle").geomadr[0]]
    # The rod runs along the mailbox's x, which points at the base: the closing crosses it.
    assert reach_grasp(env, ik, seeds, handle_at, radial_candidates(handle_at, PITCHES), s) is not None
    flag = env.model.body(PART_PREFIX + "mailbox/mailbox_flag")
    plate = env.data.geom_xpos[flag.geomadr[0] + 1]
    plate_x = env.data.xmat[flag.id].reshape(3, 3)[:, 0]  # the plate's 2 cm thickness
    assert reach_grasp(env, ik, seeds, plate, [("down", (0, 0, -1), plate_x)], s) is not None
    mailbox = env.data.body(PART_PREFIX + "mailbox").xpos
    for height in (0.19, 0.46):  # the held package standing in the mailbox; its bottom over the walls
        at = mailbox + [0.0, 0.0, height * s]
        assert reach_grasp(env, ik, seeds, at, radial_candidates(at, PITCHES), s) is not None, height
    assert 2 * mb.PACKAGE_BOXES[0][0][2] * s < jaw_width(env.robot)


def test_unknown_options_and_parameters_name_the_choices():
    with pytest.raises(ValueError, match="takes options none"):
        JuicerEnv(task="mailbox", robot="so100", obs_type="state", task_options={"lid": "open"})
    with pytest.raises(ValueError, match="damping, stiffness"):
        scaled_dynamics("hinge", 0.5, spring=1.0)
    with pytest.raises(ValueError, match="hinge, slide"):
        scaled_dynamics("ball", 0.5, damping=1.0)
