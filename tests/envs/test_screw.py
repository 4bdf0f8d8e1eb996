"""Screw threads: a leg dropped into a threaded hole is caught where the thread meets it, goes in only
as it is turned (one pitch per turn) until seated, comes free when turned back to the thread's start
(and, turned on, clicks onto the thread again, as a real one does), and the whole state round-trips
through `mj_setState`."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.tasks.geometry import add_part_body, add_ring_socket
from lerobot_juicer.envs.tasks.screw import FURNITURE_PITCH, Thread, Threads

RADIUS, HALF = 0.0075, 0.03  # the leg: a cylinder along its z, inserted tip (z = −HALF) first
TOP = 0.05  # the socket's rim height above the floor
DEPTH = 0.02  # socket depth
SEAT = 0.016  # the tip's depth when seated, 4 mm above the socket's floor
THREAD = Thread(
    name="hole",
    male="leg",
    female="block",
    mouth=(0.0, 0.0, TOP),
    axis=(0.0, 0.0, -1.0),
    tip=HALF,
    seat_depth=SEAT,
)


def _scene(thread: Thread = THREAD):
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    block = add_part_body(spec.worldbody, "block", movable=False)
    block.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, (TOP - DEPTH) / 2], pos=[0, 0, (TOP - DEPTH) / 2]
    )
    add_ring_socket(block, (0, 0, TOP - DEPTH), RADIUS + 0.001, 0.004, DEPTH, rgba=(0.5, 0.4, 0.3, 1))
    leg = add_part_body(spec.worldbody, "leg", movable=True)
    leg.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[RADIUS, HALF, 0], mass=0.02)
    threads = Threads([thread])
    threads.build(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    threads.bind(model)
    return model, data, threads


def _place(model, data, height: float, yaw: float, tilt: float = 0.0, offset: float = 0.0) -> None:
    """The leg upright above the mouth: its tip `height` above the rim, turned `yaw` about the bore."""
    q = model.joint("part/leg").qposadr[0]
    heading = -np.pi / 2 - yaw  # about the world z: the bore's frame has x along the world −y, z down
    quat_yaw = np.array([np.cos(heading / 2), 0, 0, np.sin(heading / 2)])
    quat_tilt = np.array([np.cos(tilt / 2), np.sin(tilt / 2), 0, 0])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, quat_yaw, quat_tilt)
    data.qpos[q : q + 7] = [offset, 0.0, TOP + height + HALF, *quat]
    mujoco.mj_forward(model, data)


def _run(model, data, threads, seconds: float, torque: float = 0.0, push: float = 0.0) -> None:
    """Simulate with a torque about the world z (negative: clockwise seen from above) and a downward push."""
    leg = model.body("part/leg").id
    for _ in range(int(seconds / model.opt.timestep)):
        data.xfrc_applied[leg] = [0, 0, -push, 0, 0, torque]
        mujoco.mj_step(model, data)
        threads.step(model, data)


def _tip_depth(model, data) -> float:
    return TOP - (data.xpos[model.body("part/leg").id][2] - HALF)


@pytest.mark.parametrize(("yaw", "tip_first"), [(0.3, "-z"), (2.0, "-z"), (5.0, "-z"), (2.0, "+z")])
def test_a_dropped_leg_is_caught_where_the_thread_meets_it_and_pushing_does_not_drive_it(yaw, tip_first):
    model, data, threads = _scene(replace(THREAD, tip_first=tip_first))
    _place(model, data, height=0.005, yaw=yaw, tilt=0.0 if tip_first == "-z" else np.pi)  # +z: upside down
    _run(model, data, threads, 0.5)
    assert threads.engaged(data) == [True]
    start = FURNITURE_PITCH * yaw / (2 * np.pi)
    assert _tip_depth(model, data) == pytest.approx(start, abs=5e-4)
    _run(model, data, threads, 0.5, push=5.0)  # 250 times the leg's weight, no turn
    assert _tip_depth(model, data) == pytest.approx(start, abs=1e-3)


def test_turning_drives_the_leg_in_one_pitch_per_turn_until_it_is_seated():
    model, data, threads = _scene()
    _place(model, data, height=0.003, yaw=0.5)
    _run(model, data, threads, 0.3)
    depths, turns = [_tip_depth(model, data)], [threads.turned(data)[0]]
    for _ in range(3):
        _run(model, data, threads, 0.5, torque=-0.05)  # clockwise from above: a right-hand thread tightens
        depths.append(_tip_depth(model, data))
        turns.append(threads.turned(data)[0])
    slope = np.diff(depths) / np.maximum(np.diff(turns), 1e-9)
    moved = np.diff(turns) > 0.05
    assert moved.any()
    np.testing.assert_allclose(slope[moved], FURNITURE_PITCH, rtol=0.05)
    _run(model, data, threads, 4.0, torque=-0.05)
    assert threads.turned(data)[0] == pytest.approx(THREAD.turns, abs=0.01)  # stopped at the seat
    assert _tip_depth(model, data) == pytest.approx(SEAT, abs=1e-3)


def test_turned_back_to_the_start_the_leg_comes_free_and_lifts_out():
    model, data, threads = _scene()
    _place(model, data, height=0.003, yaw=1.0)
    _run(model, data, threads, 0.3)
    _run(model, data, threads, 0.5, torque=-0.05)
    assert threads.turned(data)[0] > 0.3
    for _ in range(300):  # counter-clockwise, 10 ms at a time, until the thread lets go
        _run(model, data, threads, 0.01, torque=0.05)
        if not threads.engaged(data)[0]:
            break
    assert threads.engaged(data) == [False]
    _run(model, data, threads, 0.5, push=-0.5)  # lifted: 2.5 times its weight upward
    assert _tip_depth(model, data) < -0.01


@pytest.mark.parametrize(("tilt", "offset"), [(np.deg2rad(20), 0.0), (0.0, 0.006)])
def test_a_leg_tilted_or_off_the_axis_is_not_caught(tilt, offset):
    model, data, threads = _scene()
    _place(model, data, height=0.001, yaw=0.2, tilt=tilt, offset=offset)
    threads.step(model, data)
    assert threads.engaged(data) == [False]


def test_a_caught_thread_is_restored_by_mj_set_state():
    model, data, threads = _scene()
    _place(model, data, height=0.003, yaw=0.7)
    _run(model, data, threads, 0.3)
    _run(model, data, threads, 0.4, torque=-0.05)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    _run(model, data, threads, 0.5, torque=-0.05)
    expected = _tip_depth(model, data)

    other = mujoco.MjData(model)
    mujoco.mj_setState(model, other, state, spec)
    mujoco.mj_forward(model, other)
    assert threads.engaged(other) == [True]
    _run(model, other, threads, 0.5, torque=-0.05)
    assert _tip_depth(model, other) == pytest.approx(expected, abs=1e-6)


def test_thread_names_are_unique_and_bind_comes_first():
    with pytest.raises(ValueError, match="tip_first must be one of -z, \\+z"):
        replace(THREAD, tip_first="z")
    with pytest.raises(ValueError, match="unique"):
        Threads([THREAD, THREAD])
    with pytest.raises(RuntimeError, match="bind"):
        Threads([THREAD]).engaged(mujoco.MjData(_scene()[0]))


def test_turned_on_past_the_start_the_leg_clicks_onto_the_thread_again():
    model, data, threads = _scene()
    _place(model, data, height=0.003, yaw=1.0)
    _run(model, data, threads, 0.3)
    engaged = []
    for _ in range(300):  # counter-clockwise for 3 s, resting on the mouth under its weight
        _run(model, data, threads, 0.01, torque=0.05)
        engaged.append(threads.engaged(data)[0])
    released = engaged.index(False)
    assert True in engaged[released:]  # caught again a turn later
    assert _tip_depth(model, data) > -0.002  # and never lifted out


def test_seated_and_to_go_count_what_is_left_to_turn():
    model, data, threads = _scene()
    assert threads.to_go(data) == [None] and threads.seated(data, "leg", "block") is False
    assert threads.seated(data, "leg", "floor") is None  # no thread joins them
    _place(model, data, height=0.003, yaw=0.5)
    _run(model, data, threads, 0.3)
    [to_go] = threads.to_go(data)
    assert to_go == pytest.approx(2 * np.pi * THREAD.turns - 0.5, abs=0.02)
    assert threads.seated(data, "leg", "block") is False
    _run(model, data, threads, 5.0, torque=-0.05)
    assert threads.to_go(data)[0] == pytest.approx(0.0, abs=0.02)
    assert threads.seated(data, "leg", "block") is True
