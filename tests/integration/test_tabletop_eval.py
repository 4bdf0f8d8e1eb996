"""`lerobot-eval --env.type=juicer_tabletop --env.task=<domain>` reports one result per task of the domain."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

VENV_BIN = Path(sys.executable).parent
DOMAIN = "drawer"  # twelve tasks in one group


@pytest.mark.slow
def test_lerobot_eval_reports_every_task_of_a_domain(tmp_path):
    from lerobot_juicer.envs.configs import JuicerTabletopEnvConfig
    from lerobot_juicer.testing.policies import save_tiny_diffusion_policy

    env_cfg = JuicerTabletopEnvConfig(task=DOMAIN, obs_type="state", episode_seconds=0.2)
    tasks = env_cfg.task_names()
    save_tiny_diffusion_policy(tmp_path / "policy", env_cfg)
    cmd = [
        str(VENV_BIN / "lerobot-eval"),
        f"--policy.path={tmp_path / 'policy'}",
        "--policy.device=cpu",
        "--env.type=juicer_tabletop",
        f"--env.task={DOMAIN}",
        "--env.obs_type=state",
        "--env.episode_seconds=0.2",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        f"--output_dir={tmp_path / 'eval'}",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert len(info["per_task"]) == len(tasks) > 0
    assert {t["task_group"] for t in info["per_task"]} == {DOMAIN}
    assert sorted(t["task_id"] for t in info["per_task"]) == list(range(len(tasks)))
    assert info["overall"]["n_episodes"] == len(tasks)
    # A random policy does not open a drawer and fill it in 0.2 s.
    assert all(t["metrics"]["successes"] == [False] for t in info["per_task"])
