import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.robot_catalog import ROBOTS, get_robot
from lerobot_juicer.envs.robots import JointUnits, build_robot_spec


def _compiled(robot):
    spec = build_robot_spec(robot)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    model = spec.compile()
    return model, mujoco.MjData(model)


def _joint_values(model, data, robot):
    return np.array([data.qpos[model.joint(n).qposadr[0]] for n in robot.motor_names])


@pytest.mark.parametrize("name", list(ROBOTS))
def test_robot_compiles_and_holds_home_without_warnings(name):
    robot = ROBOTS[name]
    model, data = _compiled(robot)
    home = robot.to_sim(np.array(robot.home))
    data.qpos[[model.joint(n).qposadr[0] for n in robot.motor_names]] = home
    data.ctrl[:] = home
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    np.testing.assert_allclose(_joint_values(model, data, robot)[:-1], home[:-1], atol=np.deg2rad(1.0))


@pytest.mark.parametrize("name", list(ROBOTS))
def test_position_actuators_track_a_step_without_oscillation(name):
    robot = ROBOTS[name]
    model, data = _compiled(robot)
    start = robot.to_sim(np.array(robot.home))
    data.qpos[[model.joint(n).qposadr[0] for n in robot.motor_names]] = start
    target = start.copy()
    target[0] += np.deg2rad(20)  # pan: moves the whole arm, no contact possible
    data.ctrl[:] = target
    trace = []
    for _ in range(int(1.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        trace.append(_joint_values(model, data, robot)[0])
    trace = np.rad2deg(np.array(trace) - start[0])
    assert abs(trace[-1] - 20) < 0.5, f"final pan {trace[-1]:.2f}° for a 20° step"
    assert trace.max() < 20 + 1.0, f"overshoot to {trace.max():.2f}°"


def test_units_match_lerobot_followers():
    so100, koch = get_robot("so100"), get_robot("koch")
    assert so100.feature_names == [
        "shoulder_pan.pos",
        "shoulder_lift.pos",
        "elbow_flex.pos",
        "wrist_flex.pos",
        "wrist_roll.pos",
        "gripper.pos",
    ]
    assert so100.units is JointUnits.DEGREES and koch.units is JointUnits.RANGE_M100_100
    # Gripper 0–100 spans the jaw range; degrees are degrees; koch's ±100 spans each joint's range.
    np.testing.assert_allclose(so100.real_ranges[-1], [0, 100])
    np.testing.assert_allclose(so100.real_ranges[1], [-100, 100])
    np.testing.assert_allclose(koch.real_ranges[:-1], [[-100, 100]] * 5)
    for robot in ROBOTS.values():
        real = np.array(robot.home, float)
        np.testing.assert_allclose(robot.to_real(robot.to_sim(real)), real, atol=1e-9)


def test_unknown_robot_lists_choices():
    with pytest.raises(ValueError, match="so100, so101, koch, panda"):
        get_robot("ur10")


def test_a_user_mjcf_replaces_the_built_in_arm(tmp_path):
    from lerobot_juicer.envs.env import JuicerEnv

    robot = get_robot("so100")
    xml = tmp_path / "so100.xml"
    xml.write_text(build_robot_spec(robot).to_xml())
    builtin = JuicerEnv(robot="so100", obs_type="state")
    loaded = JuicerEnv(robot="so100", obs_type="state", robot_model=str(xml))
    a, b = builtin.reset(seed=0)[0], loaded.reset(seed=0)[0]
    for _ in range(10):
        a, b = builtin.step(a["agent_pos"] + 1.0)[0], loaded.step(b["agent_pos"] + 1.0)[0]
    # Same arm, same motion (the XML round trip rounds geometry at the 1e-6 level).
    np.testing.assert_allclose(a["agent_pos"], b["agent_pos"], atol=1e-3)
    assert np.abs(a["agent_pos"] - builtin.robot.home).max() > 4.0  # and it did move


def test_a_user_mjcf_without_the_required_names_is_refused(tmp_path):
    from lerobot_juicer.envs.robots import load_robot_model

    robot = get_robot("so100")
    spec = build_robot_spec(robot)
    spec.delete(spec.site("tcp"))
    xml = tmp_path / "no_tcp.xml"
    xml.write_text(spec.to_xml())
    with pytest.raises(ValueError, match=r"no_tcp.xml lacks site 'tcp'"):
        load_robot_model(xml, robot)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_robot_model(tmp_path / "missing.xml", robot)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_the_fingertips_reach_tips_past_tcp_beyond_the_tcp_site(name):
    """The planners' `GripperSpec.tips_past_tcp` is where the built fingers end, measured on the model."""
    robot = ROBOTS[name]
    model, data = _compiled(robot)
    mujoco.mj_forward(model, data)  # zero pose: the jaws parallel, the tcp between them
    tcp = data.site("tcp")
    approach = tcp.xmat.reshape(3, 3)[:, 2]
    pads = [model.geom(i) for i in range(model.ngeom) if model.geom(i).name.endswith(("jaw", "finger"))]
    assert len(pads) == 2
    reach = [
        float(
            (data.geom_xpos[p.id] + data.geom_xmat[p.id].reshape(3, 3)[:, 0] * p.size[0] - tcp.xpos)
            @ approach
        )
        for p in pads
    ]
    np.testing.assert_allclose(reach, robot.gripper.tips_past_tcp, atol=1e-9)
