"""`juicer-calibration-check`: poses, the per-joint fit, and the command on readings files and a robot."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lerobot_juicer.envs.ik import EndEffectorIK, IKConfig
from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.robots.calibration_check import POSES, compare, expected_readings

SCRIPT = "lerobot_juicer.scripts.juicer_calibration_check"


def _run(*args: str, stdin: str = ""):
    return subprocess.run(
        [sys.executable, "-m", SCRIPT, *args], input=stdin, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize("arm", ["so100", "so101", "koch"])
def test_pose_words_describe_the_simulated_arm(arm):
    """Each joint alone, moved as the pose words say, moves the tcp the way they say."""
    spec = get_robot(arm)
    ik = EndEffectorIK(spec, None, IKConfig())
    p0, r0 = ik.forward(np.zeros(len(spec.motor_names)))
    assert np.allclose(r0[:, 2], [1, 0, 0], atol=1e-6)  # zero pose: the gripper points straight ahead
    assert np.allclose(r0[:, 0], [0, 1, 0], atol=1e-6)  # its closing axis points to the moving jaw, left

    def moved(joint: int, degrees: float):
        q = np.zeros(len(spec.motor_names))
        q[joint] = np.deg2rad(degrees)
        return ik.forward(q)

    assert moved(0, 30)[0][1] > p0[1] + 0.05  # pan +: to the arm's left
    assert moved(1, 15)[0][0] > p0[0]  # lift +: leaning forward
    assert moved(2, 30)[0][2] < p0[2] - 0.03  # elbow +: forearm down
    assert moved(3, 30)[0][2] < p0[2] - 0.01  # wrist flex +: gripper down
    assert moved(4, 90)[1][:, 0] == pytest.approx([0, 0, 1], abs=1e-6)  # roll +: moving jaw up
    for pose in POSES[1:]:  # the posed arms stay above the table
        q = np.append(np.deg2rad(pose.body_deg), 0.0)
        assert ik.forward(q)[0][2] > 0.05


def test_matching_readings_pass_and_every_joint_is_fitted():
    readings = expected_readings("so100")
    noisy = {p: {k: v + 1.5 for k, v in joints.items()} for p, joints in readings.items()}
    report = compare("so100", noisy, threshold=10.0)
    assert report.ok
    assert [j.key for j in report.joints] == get_robot("so100").feature_names
    assert all(j.offset == pytest.approx(1.5) and j.slope == pytest.approx(1.0) for j in report.joints)


def test_offsets_and_sign_flips_are_named():
    readings = expected_readings("koch")
    for joints in readings.values():
        joints["elbow_flex.pos"] = -joints["elbow_flex.pos"] + 2.0  # servo turning the other way
        joints["shoulder_lift.pos"] += 25.0  # calibrated away from the middle pose
    report = compare("koch", readings, threshold=10.0)
    assert not report.ok
    by_key = {j.key: j for j in report.joints}
    assert by_key["elbow_flex.pos"].problems(10.0) == ["sign flipped"]
    assert by_key["elbow_flex.pos"].offset == pytest.approx(2.0)
    assert by_key["shoulder_lift.pos"].problems(10.0) == ["offset +25.0 beyond 10"]
    table = report.table()
    assert "MISMATCH" in table and "sign flipped" in table


def test_missing_poses_and_joints_are_named():
    readings = expected_readings("so100")
    with pytest.raises(ValueError, match="right_up"):
        compare("so100", {k: v for k, v in readings.items() if k != "right_up"}, 10.0)
    del readings["zero"]["gripper.pos"]
    with pytest.raises(ValueError, match="gripper.pos"):
        compare("so100", readings, 10.0)


@pytest.mark.slow
def test_command_exit_status_follows_the_readings(tmp_path):
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    readings = expected_readings("so101")
    good.write_text(json.dumps(readings))
    for joints in readings.values():
        joints["wrist_roll.pos"] = -joints["wrist_roll.pos"]
    bad.write_text(json.dumps(readings))

    ok = _run(f"--readings={good}", "--arm=so101")
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert "left_down" in ok.stderr and "moving jaw points up" in ok.stderr  # the poses are shown
    assert "OK:" in ok.stderr

    flipped = _run(f"--readings={bad}", "--arm=so101")
    assert flipped.returncode == 1
    assert "wrist_roll.pos" in flipped.stderr and "sign flipped" in flipped.stderr

    wrong = _run(f"--readings={good}", "--arm=panda")
    assert wrong.returncode != 0 and "so100, so101, koch" in wrong.stderr


@pytest.mark.slow
def test_command_reads_a_robot_through_lerobots_api_and_saves_the_readings(tmp_path):
    """The simulated follower stands in for a real one: it stays at home, so the check must fail."""
    saved = tmp_path / "readings.json"
    out = _run(
        "--robot.type=juicer_sim",
        "--robot.cameras=[]",
        f"--robot.calibration_dir={tmp_path / 'calib'}",
        f"--save_readings={saved}",
        f"--pictures={tmp_path / 'poses'}",
        stdin="\n" * len(POSES),
    )
    assert out.returncode == 1, out.stderr[-3000:]
    readings = json.loads(saved.read_text())
    assert list(readings) == [p.name for p in POSES]
    home = dict(zip(get_robot("so100").feature_names, get_robot("so100").home, strict=True))
    assert readings["zero"]["wrist_flex.pos"] == pytest.approx(home["wrist_flex.pos"], abs=2.0)
    assert sorted(p.name for p in (tmp_path / "poses").iterdir()) == sorted(f"{p.name}.png" for p in POSES)
