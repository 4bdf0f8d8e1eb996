"""`--robot.type=juicer_sim`: the simulator as a LeRobot follower, in-process and through LeRobot's CLIs."""

import numpy as np
import pytest
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from lerobot_juicer.robots.juicer_sim import JuicerSimConfig

SMALL = {"camera_height": 48, "camera_width": 64}  # not square: a swapped (h, w) shows


def _robot(tmp_path, **fields):
    from lerobot.robots import make_robot_from_config

    return make_robot_from_config(JuicerSimConfig(calibration_dir=tmp_path / "calib", **{**SMALL, **fields}))


def _real_follower(arm: str, tmp_path):
    """LeRobot's follower for `arm`, never connected, with OpenCV cameras of the SMALL size."""
    from lerobot.cameras.opencv import OpenCVCameraConfig
    from lerobot.robots.koch_follower import KochFollower, KochFollowerConfig
    from lerobot.robots.so_follower import SO100Follower, SOFollowerRobotConfig

    cams = {
        name: OpenCVCameraConfig(
            index_or_path=i, width=SMALL["camera_width"], height=SMALL["camera_height"], fps=30
        )
        for i, name in enumerate(["front", "wrist"])
    }
    common = {"port": "/dev/null", "cameras": cams, "id": "parity", "calibration_dir": tmp_path / "real"}
    if arm == "koch":
        return KochFollower(KochFollowerConfig(**common))
    return SO100Follower(SOFollowerRobotConfig(**common))


@pytest.mark.parametrize("arm", ["so100", "so101", "koch"])
def test_features_equal_the_real_followers(arm, tmp_path):
    from lerobot.utils.constants import ACTION, OBS_STR
    from lerobot.utils.feature_utils import hw_to_dataset_features

    sim, real = _robot(tmp_path, robot=arm), _real_follower(arm, tmp_path)
    assert sim.observation_features == real.observation_features
    assert sim.action_features == real.action_features
    for features, prefix in ((sim.observation_features, OBS_STR), (sim.action_features, ACTION)):
        real_features = real.observation_features if prefix == OBS_STR else real.action_features
        assert hw_to_dataset_features(features, prefix) == hw_to_dataset_features(real_features, prefix)


def test_discovery_registers_the_robot_and_the_script_teleoperator():
    from lerobot.robots import RobotConfig
    from lerobot.teleoperators import TeleoperatorConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    assert "juicer_sim" in RobotConfig.get_known_choices()
    assert "juicer_script" in TeleoperatorConfig.get_known_choices()


@pytest.mark.parametrize(
    ("fields", "choices"),
    [
        ({"cameras": ["front", "top"]}, "front, wrist"),
        ({"robot": "panda"}, "so100, so101, koch"),
        ({"task": "no_such_task"}, "peg_in_hole"),
        ({"randomness": "extreme"}, "low, med, high"),
    ],
)
def test_bad_fields_list_the_choices(fields, choices):
    with pytest.raises(ValueError, match=choices):
        JuicerSimConfig(**fields)


def test_connect_observe_act_disconnect(tmp_path):
    robot = _robot(tmp_path, fps=30)
    with pytest.raises(DeviceNotConnectedError):
        robot.get_observation()
    robot.connect()
    try:
        with pytest.raises(DeviceAlreadyConnectedError):
            robot.connect()
        assert robot.is_calibrated
        obs = robot.get_observation()
        assert set(obs) == set(robot.observation_features)
        assert obs["front"].shape == (48, 64, 3) and obs["front"].dtype == np.uint8
        assert obs["front"].std() > 0  # a rendered scene, not a blank image
        t0 = robot.env.data.time
        sent = robot.send_action({"shoulder_pan.pos": 20.0})  # the other motors hold their targets
        assert sent == {"shoulder_pan.pos": 20.0}
        for _ in range(14):
            robot.send_action({"shoulder_pan.pos": 20.0})
        assert robot.env.data.time - t0 == pytest.approx(15 / 30)
        obs = robot.get_observation()
        assert obs["shoulder_pan.pos"] > 10.0
        assert obs["wrist_flex.pos"] == pytest.approx(85.0, abs=2.0)  # home target held
        assert robot.send_action({"shoulder_pan.pos": 500.0})["shoulder_pan.pos"] == 110.0  # the limit
        with pytest.raises(ValueError, match="shoulder_pan.pos"):
            robot.send_action({"elbow.pos": 1.0})
    finally:
        robot.disconnect()
    assert not robot.is_connected


def test_max_relative_target_caps_each_step_as_on_the_real_follower(tmp_path):
    robot = _robot(tmp_path, cameras=[], max_relative_target=5.0)
    robot.connect()
    try:
        sent = robot.send_action({"shoulder_pan.pos": 40.0, "gripper.pos": 32.0})
        assert sent["shoulder_pan.pos"] == pytest.approx(5.0, abs=1e-3)
        assert sent["gripper.pos"] == pytest.approx(32.0)
    finally:
        robot.disconnect()


def test_sim_state_resets_and_replays_bit_for_bit(tmp_path):
    robot = _robot(tmp_path, cameras=["wrist"])
    robot.connect()
    try:
        saved = robot.sim_state
        actions = [{"shoulder_pan.pos": 2.0 * i, "gripper.pos": 30.0 + i} for i in range(10)]
        first = []
        for a in actions:
            robot.send_action(a)
            first.append(robot.get_observation())
        robot.env.set_state(saved)
        for a, before in zip(actions, first, strict=True):
            robot.send_action(a)
            after = robot.get_observation()
            assert after["shoulder_pan.pos"] == before["shoulder_pan.pos"]
            np.testing.assert_array_equal(after["wrist"], before["wrist"])
    finally:
        robot.disconnect()


def test_keyboard_and_gamepad_actions_move_the_tcp(tmp_path):
    robot = _robot(tmp_path, cameras=[])
    robot.connect()
    try:
        x0 = robot.env.ee_pose()[0]
        for _ in range(15):
            robot.send_action({"w": None})  # LeRobot's keyboard: the keys held
        x1 = robot.env.ee_pose()[0]
        assert x1 - x0 > 0.02
        for _ in range(15):
            robot.send_action({"delta_x": -1.0, "delta_y": 0.0, "delta_z": 0.0, "gripper": 1})
        assert robot.env.ee_pose()[0] < x1 - 0.02
        robot.send_action({"space": None})  # toggles the gripper open (it starts at 30 of 100)
        assert robot.send_action({})["gripper.pos"] == pytest.approx(60.0)
    finally:
        robot.disconnect()


def test_episode_s_draws_the_next_seed(tmp_path):
    robot = _robot(tmp_path, cameras=[], seed=7, episode_s=0.2)
    robot.connect()
    try:
        start = robot.sim_state
        for _ in range(6):
            robot.send_action({})
        assert robot.scene_seed == 8
        assert robot.env.data.time == 0.0
        assert not np.array_equal(robot.sim_state, start)  # another layout
    finally:
        robot.disconnect()


def test_state_log_has_one_state_per_observation(tmp_path):
    log = tmp_path / "states.npz"
    robot = _robot(tmp_path, cameras=[], state_log=log)
    robot.connect()
    for i in range(4):
        robot.get_observation()
        robot.send_action({"shoulder_pan.pos": float(i)})
    state = robot.sim_state
    robot.get_observation()
    robot.disconnect()
    saved = np.load(log)
    assert saved["state"].shape[0] == saved["time"].shape[0] == 5
    np.testing.assert_array_equal(saved["state"][-1], state)
    np.testing.assert_allclose(saved["time"], np.arange(5) / 30, atol=1e-9)


def test_each_scene_ends_with_its_verdict_solved_or_the_unmet_condition(tmp_path, caplog):
    import json
    import logging

    from lerobot_juicer.testing.assembly_states import put_at_assembled_pose

    log = tmp_path / "states.npz"
    robot = _robot(tmp_path, cameras=[], state_log=log)
    robot.connect()
    put_at_assembled_pose(robot.env, robot.env.task_impl.assemblies[0])
    robot.send_action({})
    robot.reset_scene()  # seed 1: the peg where the scene put it
    for _ in range(3):
        robot.send_action({})
    with caplog.at_level(logging.INFO):
        robot.disconnect()
    first, second = json.loads(str(np.load(log)["scenes"]))
    assert first["seed"] == 0 and first["solved"] and first["solved_at_s"] == pytest.approx(1 / 30)
    assert second["seed"] == 1 and not second["solved"] and second["steps"] == 3
    [reason] = second["unmet"]
    assert reason.startswith("peg not in place on hole_block: ") and " cm from its assembled" in reason
    assert f"scene seed 1 not solved after 0.10 s: {reason}" in caplog.text


def test_task_description_is_the_envs_instruction(tmp_path):
    from lerobot_juicer.envs.env import JuicerEnv

    robot = _robot(tmp_path, task="one_leg", cameras=[])
    assert robot.task_description == JuicerEnv(task="one_leg", obs_type="state").task_description


@pytest.mark.parametrize(
    ("script", "message"),
    [("[]", "non-empty"), ('[{"shoulder_pan.pos": 1.0}, ["w"]]', "mixes"), ("{", "cannot read")],
)
def test_script_teleoperator_rejects_bad_scripts(tmp_path, script, message):
    from lerobot_juicer.teleoperators.juicer_script.juicer_script import load_script

    path = tmp_path / "script.json"
    path.write_text(script)
    with pytest.raises(ValueError, match=message):
        load_script(path)


def test_script_teleoperator_replays_then_holds(tmp_path):
    from lerobot.teleoperators import make_teleoperator_from_config

    from lerobot_juicer.teleoperators.juicer_script import JuicerScriptConfig

    path = tmp_path / "keys.json"
    path.write_text('[["w"], "space", []]')
    keys = make_teleoperator_from_config(JuicerScriptConfig(path=path, calibration_dir=tmp_path))
    keys.connect()
    assert [keys.get_action() for _ in range(4)] == [{"w": None}, {"space": None}, {}, {}]
    path.write_text('[{"gripper.pos": 10.0}, {"gripper.pos": 20.0}]')
    joints = make_teleoperator_from_config(JuicerScriptConfig(path=path, calibration_dir=tmp_path))
    joints.connect()
    assert [joints.get_action()["gripper.pos"] for _ in range(3)] == [10.0, 20.0, 20.0]
