"""Sim teleop, headless: scripted keys and fake LeRobot devices drive the simulated follower."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_juicer.datagen.recording.episode import Source, Undo, Wait
from lerobot_juicer.datagen.recording.recorder import record_episode
from lerobot_juicer.datagen.teleop import (
    TELEOP_KINDS,
    GamepadDevice,
    GripperCommand,
    LiveKeyboard,
    ScriptedKeys,
    TeleopClosedError,
    TeleopEvent,
    TeleopUnavailableError,
    describe_keymap,
    make_teleop_expert,
)
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.transforms import rot6d_to_matrix

SEED = 3


@pytest.fixture(scope="module")
def env():
    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
    yield env
    env.close()


def drive(env, expert, seed=SEED):
    """Step `expert` until it is done, outside the recorder; returns the joint targets it sent."""
    env.reset(seed=seed)
    expert.reset(env, np.random.default_rng(seed))
    actions = []
    while (action := expert.act(None)) is not None:
        assert not isinstance(action, Undo)
        if isinstance(action, Wait):
            continue
        actions.append(action)
        env.step(action)
    return actions


class StateSpy:
    """Wraps an expert and notes `env.get_state()` at every `act`: the state its frame will store."""

    def __init__(self, inner):
        self.inner, self.log = inner, []

    def reset(self, env, rng):
        self.env = env
        self.inner.reset(env, rng)

    def act(self, observation):
        state = self.env.get_state()
        action = self.inner.act(observation)
        self.log.append((state, action))
        return action


class FakeLeader:
    """Stands in for a LeRobot leader arm: `get_action()` gives `<motor>.pos` in follower units."""

    def __init__(self, reading: dict[str, float]):
        self.reading, self.is_connected = reading, False

    def connect(self):
        self.is_connected = True

    def disconnect(self):
        self.is_connected = False

    def get_action(self):
        return dict(reversed(self.reading.items()))  # LeRobot promises no particular order


@pytest.mark.parametrize(
    ("key", "axis", "sign"), [("w", 0, 1), ("s", 0, -1), ("a", 1, 1), ("d", 1, -1), ("e", 2, 1), ("q", 2, -1)]
)
def test_held_key_moves_the_tcp_in_its_direction(env, key, axis, sign):
    env.reset(seed=SEED)
    start = env.ee_pose()[:3]
    drive(env, make_teleop_expert("scripted", steps=[key] * 20))
    moved = env.ee_pose()[:3] - start
    assert sign * moved[axis] > 0.05  # 20 steps × 4 mm, less the arm's lag
    assert np.abs(np.delete(moved, axis)).max() < 0.01


def test_arrow_keys_pitch_and_roll_the_gripper(env):
    drive(env, make_teleop_expert("scripted", steps=["right"] * 10, rotation_step=0.04))
    roll = env.joint_positions()[env.robot.motor_names.index("wrist_roll")]
    assert roll == pytest.approx(np.rad2deg(0.4), abs=3.0)  # roll is the wrist_roll motor

    env.reset(seed=SEED)
    before = rot6d_to_matrix(env.ee_pose()[3:9])[:, 2]  # approach axis; home: ~75° below horizontal
    drive(env, make_teleop_expert("scripted", steps=["up"] * 10, rotation_step=0.04))
    after = rot6d_to_matrix(env.ee_pose()[3:9])[:, 2]
    assert after[2] > before[2]  # the fingers tipped up…
    assert np.arccos(before @ after) == pytest.approx(0.4, abs=0.05)  # …by 10 steps' worth


def test_space_toggles_the_gripper_once_per_press(env):
    steps = [[]] * 2 + [["space"]] * 3 + [[]] * 30 + ["space"] + [[]] * 30
    actions = drive(env, make_teleop_expert("scripted", steps=steps, gripper_open=70.0, gripper_closed=0.0))
    gripper = [a[-1] for a in actions]
    assert len(gripper) == 64  # the two idle steps before the first press are not recorded
    assert set(gripper[:33]) == {70.0}  # the press opens (past halfway counts as open); holding is one press
    assert set(gripper[33:]) == {0.0}  # the next press closes
    jaw = env.joint_positions()[-1]
    assert jaw < 15.0  # the simulated jaw followed the target


def test_undo_restores_the_exact_state_and_drops_ten_frames(env):
    undone = ["space"] + ["e"] * 9  # the 10 frames to take back, with a gripper toggle among them
    expert = make_teleop_expert("scripted", steps=["w"] * 15 + undone + ["u"] + undone + ["enter"])
    spy = StateSpy(expert)
    episode = record_episode(env, spy, seed=SEED, source=Source.TELEOP)

    states = [s for s, _ in spy.log]
    actions = [a for _, a in spy.log]
    assert actions[25] == Undo(10) and actions[-1] is None
    # After the undo the simulation is exactly where it was 10 frames before it.
    assert not np.array_equal(states[25], states[15])
    np.testing.assert_array_equal(states[26], states[15])
    # The expert's own target went back too: the same keys replay the same joint targets, bit for bit.
    for replayed, original in zip(actions[26:36], actions[15:25], strict=True):
        np.testing.assert_array_equal(replayed, original)

    assert len(episode) == 25 and episode.source is Source.TELEOP
    kept = list(range(15)) + list(range(26, 36))
    for frame, i in zip(episode.frames, kept, strict=True):
        np.testing.assert_array_equal(frame.sim_state, states[i])
        np.testing.assert_array_equal(frame.action, actions[i])

    # Replaying the kept actions from the first frame's state reproduces the final state bit for bit.
    final = states[-1]
    env.reset(seed=SEED)
    env.set_state(episode.frames[0].sim_state)
    for frame in episode.frames:
        np.testing.assert_array_equal(env.get_state(), frame.sim_state)
        env.step(frame.action)
    np.testing.assert_array_equal(env.get_state(), final)


def test_undo_near_the_start_goes_back_to_the_first_frame(env):
    spy = StateSpy(make_teleop_expert("scripted", steps=["w"] * 3 + ["u"] + ["a"] * 2 + ["enter"]))
    episode = record_episode(env, spy, seed=SEED, source=Source.TELEOP)
    assert spy.log[3][1] == Undo(3)
    np.testing.assert_array_equal(spy.log[4][0], spy.log[0][0])
    assert len(episode) == 2


def test_done_ends_the_episode_and_discard_marks_it(env):
    expert = make_teleop_expert("scripted", steps=["w"] * 5 + ["enter"] + ["w"] * 20)
    episode = record_episode(env, expert, seed=SEED, source=Source.TELEOP)
    assert len(episode) == 5 and not expert.discarded

    expert = make_teleop_expert("scripted", steps=["w"] * 4 + ["backspace"] + ["w"] * 20)
    assert len(record_episode(env, expert, seed=SEED)) == 4 and expert.discarded

    expert = make_teleop_expert("scripted", steps=["w"] * 7)  # a script that runs out is done
    assert len(record_episode(env, expert, seed=SEED)) == 7 and not expert.discarded


def test_recording_starts_at_the_first_input(env):
    expert = make_teleop_expert("scripted", steps=[[]] * 20 + ["w"] * 5)
    episode = record_episode(env, expert, seed=SEED, source=Source.TELEOP)
    assert len(episode) == 5
    env.reset(seed=SEED)
    np.testing.assert_array_equal(episode.frames[0].sim_state, env.get_state())  # nothing ran before it

    expert = make_teleop_expert("scripted", steps=[[]] * 20 + ["w"] * 5, start_on_input=False)
    assert len(record_episode(env, expert, seed=SEED)) == 25


def test_a_leader_arm_resting_where_the_follower_stands_is_not_input(env):
    env.reset(seed=SEED)
    resting = dict(zip(env.robot.feature_names, np.asarray(env.robot.home) + 1.0, strict=True))
    expert = make_teleop_expert("so100_leader", teleop=FakeLeader(resting), keys=ScriptedKeys([[]] * 30))
    assert len(record_episode(env, expert, seed=SEED)) == 0  # within the 2-unit dead band: never started
    expert.close()


def test_tcp_target_stays_above_the_table(env):
    expert = make_teleop_expert("scripted", steps=["q"] * 60, min_height=0.03)
    drive(env, expert)
    assert expert.tcp_target[2] >= 0.03
    assert env.ee_pose()[2] > 0.02


def test_a_leader_arm_reading_is_the_joint_target(env):
    target = np.array([20.0, 10.0, -20.0, 60.0, 30.0, 50.0])
    leader = FakeLeader(dict(zip(env.robot.feature_names, target, strict=True)))
    expert = make_teleop_expert("so100_leader", teleop=leader, keys=ScriptedKeys([[]] * 60))
    episode = record_episode(env, expert, seed=SEED, source=Source.TELEOP)
    assert len(episode) == 60 and leader.is_connected
    for frame in episode.frames:
        np.testing.assert_array_equal(frame.action, target)  # reordered to the follower's motor order
    np.testing.assert_allclose(env.joint_positions(), target, atol=2.0)  # the follower got there
    expert.close()
    assert not leader.is_connected


def test_leader_rate_limit_and_undo_keys(env):
    leader = FakeLeader(
        dict(zip(env.robot.feature_names, [20.0, 10.0, -20.0, 60.0, 30.0, 50.0], strict=True))
    )
    keys = ScriptedKeys([[]] * 12 + ["u"] + [[]] * 3)
    spy = StateSpy(make_teleop_expert("so100_leader", teleop=leader, keys=keys, max_joint_step=1.0))
    episode = record_episode(env, spy, seed=SEED)
    home = np.asarray(env.robot.home)
    steps = np.diff([home] + [f.action for f in episode.frames], axis=0)
    assert np.abs(steps).max() <= 1.0 + 1e-9
    assert len(episode) == 5  # 12 frames, 10 undone, 3 more
    # After the undo the ramp restarts from the restored target, as if the undone frames never happened.
    np.testing.assert_array_equal(episode.frames[2].action, spy.log[2][1])


def test_a_lerobot_leader_in_other_units_is_refused(tmp_path):
    koch_env = JuicerEnv(robot="koch", obs_type="state")
    expert = make_teleop_expert("so100_leader", port="/dev/null", keys=None, calibration_dir=tmp_path)
    assert type(expert.device.teleop).__name__ == "SOLeader"  # LeRobot's own class, not connected
    koch_env.reset(seed=0)
    with pytest.raises(ValueError, match="degrees"):
        expert.reset(koch_env, np.random.default_rng(0))
    koch_env.close()
    with pytest.raises(ValueError, match="port"):
        make_teleop_expert("koch_leader", keys=None)


def test_unknown_kinds_list_the_valid_ones():
    with pytest.raises(ValueError, match="unknown teleop kind 'spacemouse'") as info:
        make_teleop_expert("spacemouse")
    for kind in ("keyboard", "scripted", "gamepad", "so100_leader", "so101_leader", "koch_leader"):
        assert kind in TELEOP_KINDS and kind in str(info.value)


def test_key_maps_and_scripts_are_validated():
    with pytest.raises(ValueError, match="unknown key-map controls"):
        ScriptedKeys([], keymap={"w": "+forward"})
    with pytest.raises(ValueError, match="does not bind"):
        ScriptedKeys(["w", "spcae"])
    help_text = describe_keymap()
    assert "undo: u" in help_text and "+x: w" in help_text


def test_live_keyboard_fails_clearly_without_a_display():
    from lerobot.utils.keyboard_input import pynput_can_capture

    if pynput_can_capture():
        pytest.skip("this machine has a keyboard pynput can capture")
    with pytest.raises(TeleopUnavailableError, match="ScriptedKeys") as info:
        make_teleop_expert("keyboard")
    assert "so100_leader" in str(info.value)


class FakeKey:
    """pynput's special keys (`Key.space`…) carry a `name`; KeyboardTeleop passes them through."""

    def __init__(self, name):
        self.name = name


class FakeKeyboard:
    def __init__(self):
        self.held, self.is_connected = {}, False

    def connect(self):
        self.is_connected = True

    def disconnect(self):
        self.is_connected = False

    def get_action(self):
        return self.held


def test_live_keyboard_reads_lerobot_keyboard_actions():
    device = FakeKeyboard()
    keyboard = LiveKeyboard(teleop=device)
    keyboard.connect()
    device.held = {"W": None, FakeKey("space"): None, FakeKey("enter"): None}
    command = keyboard.poll()
    assert command.motion[0] == 1.0 and command.gripper is GripperCommand.TOGGLE
    assert command.events == {TeleopEvent.DONE}
    assert keyboard.poll().gripper is GripperCommand.STAY  # still held: no second press
    device.disconnect()  # LeRobot's keyboard stops on Esc
    with pytest.raises(TeleopClosedError):
        keyboard.poll()


class FakeGamepad:
    """LeRobot's `GamepadTeleop` surface: deltas + gripper 0/1/2 and the episode-event flags."""

    def __init__(self, action, flags):
        self.action, self.flags, self.is_connected, self.gamepad = action, flags, True, None

    def get_action(self):
        return self.action

    def get_teleop_events(self):
        return self.flags


def test_gamepad_source_maps_lerobot_gamepad_output():
    from lerobot.teleoperators.utils import TeleopEvents

    action = {"delta_x": 1.0, "delta_y": -0.5, "delta_z": 0.0, "gripper": 2}
    command = GamepadDevice(teleop=FakeGamepad(action, {TeleopEvents.SUCCESS: True})).poll()
    np.testing.assert_array_equal(command.motion, [1.0, -0.5, 0.0, 0.0, 0.0, 0.0])
    assert command.gripper is GripperCommand.OPEN and command.events == {TeleopEvent.DONE}
    flags = {TeleopEvents.TERMINATE_EPISODE: True, TeleopEvents.RERECORD_EPISODE: True}
    assert GamepadDevice(teleop=FakeGamepad(action, flags)).poll().events == {TeleopEvent.UNDO}
    flags = {TeleopEvents.TERMINATE_EPISODE: True}
    assert GamepadDevice(teleop=FakeGamepad(action, flags)).poll().events == {TeleopEvent.DISCARD}


def test_gamepad_without_its_package_fails_clearly():
    from lerobot.utils.import_utils import _pygame_available

    if _pygame_available:
        pytest.skip("pygame is installed")
    with pytest.raises(TeleopUnavailableError, match="pygame"):
        make_teleop_expert("gamepad")
