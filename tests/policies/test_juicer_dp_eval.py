"""The other half of the train/eval loop: a checkpoint written by lerobot-train runs in lerobot-eval."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.policies.conftest import TINY_IMAGE_SHAPE


@pytest.mark.slow
def test_lerobot_eval_runs_a_lerobot_train_checkpoint_in_our_env(trained_checkpoint, tmp_path):
    _, height, width = TINY_IMAGE_SHAPE
    cmd = [
        str(Path(sys.executable).parent / "lerobot-eval"),
        f"--policy.path={trained_checkpoint}",
        "--policy.device=cpu",
        "--env.type=juicer_assembly",
        "--env.task=peg_in_hole",
        "--env.robot=so100",
        f"--env.observation_height={height}",
        f"--env.observation_width={width}",
        "--env.episode_seconds=1.0",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--eval.use_async_envs=false",
        f"--output_dir={tmp_path}",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    info = json.loads((tmp_path / "eval_info.json").read_text())
    successes = [x for task in info["per_task"] for x in task["metrics"]["successes"]]
    assert info["overall"]["n_episodes"] == len(successes) == 2
    # One second cannot assemble anything: the env's success, not a default, reaches the figure.
    assert successes == [False, False]
    assert info["overall"]["pc_success"] == 0.0
