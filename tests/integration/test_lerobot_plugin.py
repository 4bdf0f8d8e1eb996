"""The plugin as LeRobot sees it: discovery, CLI, dataset schema parity, and lerobot-eval end to end."""

import json
import subprocess
import sys
from pathlib import Path

import av
import pytest

VENV_BIN = Path(sys.executable).parent
OUR_ENV_TYPES = {"juicer_assembly", "juicer_tabletop"}


def _known_policy_types() -> set[str]:
    from lerobot.configs.policies import PreTrainedConfig

    return set(PreTrainedConfig.get_known_choices())


def test_register_third_party_plugins_finds_every_type_we_ship():
    from lerobot.envs.configs import EnvConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    assert set(EnvConfig.get_known_choices()) >= OUR_ENV_TYPES
    assert "juicer_dp" in _known_policy_types()


def test_discovery_import_stays_light():
    """Importing the discovery module must not drag in MuJoCo, planners or our model code."""
    code = (
        "import sys, lerobot.envs.configs, lerobot.configs.policies\n"
        "before = set(sys.modules)\n"
        "import lerobot_policy_juicer\n"
        "new = set(sys.modules) - before\n"
        "heavy = sorted(m for m in new if m.split('.')[0] in {'mujoco', 'mink', 'ompl', 'trimesh', 'torchvision',"
        " 'transformers', 'diffusers'} or 'modeling_juicer_dp' in m)\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"heavy modules imported at discovery: {out.stdout}"


def test_lerobot_train_help_lists_our_types():
    out = subprocess.run(
        [str(VENV_BIN / "lerobot-train"), "--help"], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    for name in OUR_ENV_TYPES | {"juicer_dp"}:
        assert name in out.stdout, f"{name} missing from lerobot-train --help"


def test_so100_features_equal_the_real_followers():
    from lerobot.cameras.opencv import OpenCVCameraConfig
    from lerobot.robots.so_follower import SO100Follower, SO100FollowerConfig
    from lerobot.utils.constants import ACTION, OBS_STR
    from lerobot.utils.feature_utils import hw_to_dataset_features

    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    cams = {
        name: OpenCVCameraConfig(index_or_path=i, width=224, height=224, fps=30)
        for i, name in enumerate(["front", "wrist"])
    }
    robot = SO100Follower(SO100FollowerConfig(port="/dev/null", cameras=cams, id="parity"))  # never connected
    real = {
        **hw_to_dataset_features(robot.action_features, ACTION, use_video=True),
        **hw_to_dataset_features(robot.observation_features, OBS_STR, use_video=True),
    }
    ours = JuicerAssemblyEnvConfig(task="peg_in_hole", robot="so100").dataset_features(use_video=True)
    norm = lambda fts: {k: {**v, "shape": tuple(v["shape"])} for k, v in fts.items()}  # noqa: E731
    assert norm(ours) == norm(real)


@pytest.mark.slow
@pytest.mark.parametrize("use_async", [False, True])
def test_lerobot_eval_runs_two_episodes(tmp_path, use_async):
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole", robot="so100", obs_type="state", episode_seconds=1.0
    )
    from lerobot_juicer.testing.policies import save_tiny_diffusion_policy

    save_tiny_diffusion_policy(tmp_path / "policy", env_cfg)
    cmd = [
        str(VENV_BIN / "lerobot-eval"),
        f"--policy.path={tmp_path / 'policy'}",
        "--policy.device=cpu",
        "--env.type=juicer_assembly",
        "--env.task=peg_in_hole",
        "--env.robot=so100",
        "--env.obs_type=state",
        "--env.observation_height=64",  # the quick pipeline's size: videos are drawn at 224 px regardless
        "--env.observation_width=64",
        "--env.episode_seconds=1.0",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        f"--eval.use_async_envs={str(use_async).lower()}",
        f"--output_dir={tmp_path / 'eval'}",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == 2
    assert overall["pc_success"] == 0.0  # a random policy does not insert the peg within 1 s
    videos = sorted((tmp_path / "eval" / "videos").rglob("*.mp4"))
    assert len(videos) == 2
    with av.open(str(videos[0])) as container:
        frame = next(container.decode(video=0))
    assert (frame.width, frame.height) == (224, 224)  # the env's visualization size, not the 64 px obs
