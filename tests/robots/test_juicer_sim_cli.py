"""LeRobot's own scripts against `--robot.type=juicer_sim`: teleoperate, record, replay, rollout.

Each test runs the installed console script in a subprocess; the robot's `state_log` (one simulation
state per observation) is what the assertions read, so they check what the simulator did.
"""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

VENV_BIN = Path(sys.executable).parent
ROBOT = ["--robot.type=juicer_sim", "--robot.camera_height=48", "--robot.camera_width=64"]
MOTORS = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]
SO100_HOME = [0.0, -5.0, -5.0, 85.0, 0.0, 30.0]
CLI_TIMEOUT = 300


def _instruction() -> str:
    from lerobot_juicer.envs.tasks import get_task_class

    return get_task_class("peg_in_hole")().description


def _run(tmp_path: Path, script: str, *args: str, extra_env: dict | None = None):
    env = {**os.environ, "HF_LEROBOT_HOME": str(tmp_path / "lerobot_home"), **(extra_env or {})}
    cmd = [str(VENV_BIN / script), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=CLI_TIMEOUT, env=env)


def _ok(out) -> str:
    text = out.stdout + out.stderr
    assert out.returncode == 0, text[-4000:]
    return text


def _tcp_x(states: np.ndarray) -> np.ndarray:
    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
    xs = []
    for state in states:
        env.set_state(state)
        xs.append(env.ee_pose()[0])
    return np.asarray(xs)


@pytest.mark.slow
def test_lerobot_teleoperate_with_scripted_keys_moves_the_arm(tmp_path):
    script = tmp_path / "keys.json"
    script.write_text(json.dumps([["w"]] * 40))
    log = tmp_path / "states.npz"
    _ok(
        _run(
            tmp_path,
            "lerobot-teleoperate",
            *ROBOT,
            f"--robot.state_log={log}",
            "--teleop.type=juicer_script",
            f"--teleop.path={script}",
            "--fps=30",
            "--teleop_time_s=2",
        )
    )
    states = np.load(log)["state"]
    assert len(states) >= 10
    assert np.diff(_tcp_x(states[[0, -1]]))[0] > 0.02  # w moves the tcp forward, 4 mm per step


def _display_tools_missing() -> str | None:
    if importlib.util.find_spec("pynput") is None:
        return "pynput is not installed (pip install 'lerobot[pynput-dep]')"
    if shutil.which("Xvfb") is None:
        return "Xvfb is not installed (apt-get install xvfb)"
    return None


# LeRobot's teleoperate entry point, with a thread that taps w through X (XTEST) over and over, held 90 %
# of the time. The thread shares the CLI's process: pynput's listener did not see keys that another
# process injected into Xvfb.
TELEOPERATE_TAPPING_W = """
import sys, threading, time

def tap():
    from pynput.keyboard import Controller
    keys = Controller()
    while True:
        keys.press("w"); time.sleep(0.09); keys.release("w"); time.sleep(0.01)

threading.Thread(target=tap, daemon=True).start()
from lerobot.scripts.lerobot_teleoperate import main
sys.argv = ["lerobot-teleoperate", *sys.argv[1:]]
main()
"""


@pytest.mark.slow
@pytest.mark.skipif(_display_tools_missing() is not None, reason=str(_display_tools_missing()))
def test_lerobot_teleoperate_with_the_keyboard_under_xvfb(tmp_path):
    """LeRobot's own `keyboard` teleoperator (pynput) on a virtual X display, keys typed through X."""
    xvfb = subprocess.Popen(
        ["Xvfb", "-displayfd", "1", "-screen", "0", "320x240x24", "-nolisten", "tcp"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        display = ":" + xvfb.stdout.readline().strip()
        log = tmp_path / "states.npz"
        args = [*ROBOT, f"--robot.state_log={log}", "--teleop.type=keyboard", "--fps=30", "--teleop_time_s=3"]
        env = {**os.environ, "DISPLAY": display, "HF_LEROBOT_HOME": str(tmp_path / "lerobot_home")}
        cmd = [sys.executable, "-c", TELEOPERATE_TAPPING_W, *args]
        text = _ok(subprocess.run(cmd, capture_output=True, text=True, timeout=CLI_TIMEOUT, env=env))
    finally:
        xvfb.kill()
    assert "pynput is available" in text  # LeRobot's own listener, not its headless fallback
    states = np.load(log)["state"]
    assert np.diff(_tcp_x(states[[0, -1]]))[0] > 0.02


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One episode recorded by `lerobot-record` from a scripted joint-target teleoperator."""
    tmp = tmp_path_factory.mktemp("record")
    steps = [
        {f"{m}.pos": v for m, v in zip(MOTORS, [0.5 * i, -5.0, -5.0, 85.0, 0.0, 30.0 + 0.5 * i], strict=True)}
        for i in range(120)
    ]
    (tmp / "joints.json").write_text(json.dumps(steps))
    out = _run(
        tmp,
        "lerobot-record",
        *ROBOT,
        f"--robot.state_log={tmp / 'record.npz'}",
        "--teleop.type=juicer_script",
        f"--teleop.path={tmp / 'joints.json'}",
        "--dataset.repo_id=local/juicer_sim_record",
        f"--dataset.root={tmp / 'dataset'}",
        "--dataset.num_episodes=1",
        "--dataset.episode_time_s=2",
        "--dataset.reset_time_s=0",
        "--dataset.push_to_hub=false",
        "--dataset.no_stamp=true",
        f"--dataset.single_task={_instruction()}",
        "--play_sounds=false",
    )
    _ok(out)
    return {"root": tmp / "dataset", "log": tmp / "record.npz", "steps": steps, "tmp": tmp}


@pytest.mark.slow
def test_lerobot_record_writes_the_followers_dataset(recorded, tmp_path):
    from lerobot.datasets import LeRobotDataset
    from lerobot.utils.constants import ACTION, OBS_STR
    from lerobot.utils.feature_utils import hw_to_dataset_features

    from tests.robots.test_juicer_sim import _real_follower

    dataset = LeRobotDataset("local/juicer_sim_record", root=recorded["root"])
    real = _real_follower("so100", tmp_path)
    expected = {
        **hw_to_dataset_features(real.action_features, ACTION),
        **hw_to_dataset_features(real.observation_features, OBS_STR),
    }
    for key, feature in expected.items():
        assert dataset.features[key]["dtype"] == feature["dtype"]
        assert tuple(dataset.features[key]["shape"]) == tuple(feature["shape"])
        assert dataset.features[key]["names"] == feature["names"]
    log = np.load(recorded["log"])
    assert dataset.num_episodes == 1 and dataset.num_frames == len(log["joints"]) >= 10
    frame = dataset[dataset.num_frames - 1]
    np.testing.assert_allclose(frame["observation.state"].numpy(), log["joints"][-1], atol=1e-4)
    first = dataset[0]
    np.testing.assert_allclose(first["action"].numpy(), list(recorded["steps"][0].values()))
    np.testing.assert_allclose(first["observation.state"].numpy(), SO100_HOME, atol=1e-4)
    assert first["observation.images.front"].shape == (3, 48, 64)
    assert first["task"] == _instruction()


@pytest.mark.slow
def test_lerobot_replay_reproduces_the_recorded_episode(recorded):
    log = recorded["tmp"] / "replay.npz"
    _ok(
        _run(
            recorded["tmp"],
            "lerobot-replay",
            *ROBOT,
            f"--robot.state_log={log}",
            "--dataset.repo_id=local/juicer_sim_record",
            f"--dataset.root={recorded['root']}",
            "--dataset.episode=0",
            "--play_sounds=false",
        )
    )
    original, replayed = np.load(recorded["log"])["state"], np.load(log)["state"]
    assert replayed.shape == original.shape
    np.testing.assert_array_equal(replayed, original)  # same seed, same actions: the same simulation


@pytest.fixture(scope="module")
def juicer_dp_checkpoint(tmp_path_factory) -> Path:
    """A tiny random `juicer_dp` (two 48x64 cameras, language from a tiny random CLIP)."""
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
    from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
    from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy
    from lerobot_juicer.testing.policies import save_random_policy
    from tests.policies.conftest import TINY_POLICY_OVERRIDES, write_tiny_clip

    tmp = tmp_path_factory.mktemp("policy")
    clip = write_tiny_clip(tmp / "clip")
    env_cfg = JuicerAssemblyEnvConfig(observation_height=48, observation_width=64)
    fields = {k: v for k, v in TINY_POLICY_OVERRIDES.items() if k != "device"}
    save_random_policy(
        tmp / "policy", env_cfg, JuicerDPConfig, JuicerDPPolicy, text_encoder=str(clip), **fields
    )
    return tmp / "policy"


def _rollout(tmp_path, checkpoint, *robot_args, duration=12):
    return _run(
        tmp_path,
        "lerobot-rollout",
        *ROBOT,
        *robot_args,
        f"--policy.path={checkpoint}",
        "--policy.device=cpu",
        f"--task={_instruction()}",
        f"--duration={duration}",
        "--fps=30",
        "--play_sounds=false",
        "--return_to_initial_position=false",
    )


@pytest.mark.slow
def test_lerobot_rollout_runs_a_juicer_dp_checkpoint(juicer_dp_checkpoint, tmp_path):
    log = tmp_path / "states.npz"
    text = _ok(_rollout(tmp_path, juicer_dp_checkpoint, f"--robot.state_log={log}"))
    joints = np.load(log)["joints"]
    assert len(joints) >= 3  # the rollout's initial reading, then at least two control steps
    assert np.abs(joints[-1] - SO100_HOME).max() > 0.5  # the policy's targets moved the arm
    assert "The last scene is not solved" in text  # a random policy; the robot says why not


@pytest.mark.slow
def test_lerobot_rollout_names_the_inputs_the_robot_lacks(juicer_dp_checkpoint, tmp_path):
    out = _rollout(tmp_path, juicer_dp_checkpoint, "--robot.cameras=[front]", duration=30)
    assert out.returncode != 0
    assert "observation.images.wrist" in (out.stdout + out.stderr)[-3000:]
