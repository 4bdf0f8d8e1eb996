"""The scalingup recipe at a tiny size: juicer-explore → lerobot-train → lerobot-eval → report, through the real
tools, and the report's per-task table is the evaluation's and the exploration's own counts."""

import json

import pytest

from lerobot_juicer.explore.command import ATTEMPTS_FILE
from lerobot_juicer.pipeline.loop import PipelineConfig, PipelineEnvConfig, run
from lerobot_juicer.pipeline.scalingup_report import task_rows


@pytest.mark.slow
@pytest.mark.timeout(1800)  # two LeRobot subprocesses and one explored episode: ~4 min alone, more under load
def test_scalingup_recipe_runs_end_to_end_and_reports_real_counts(tmp_path):
    cfg = PipelineConfig(
        recipe="scalingup",
        env=PipelineEnvConfig(task="transport"),  # the cheapest domain (about 3 CPU s per explored episode)
        output_dir=tmp_path / "p",
        explore_episodes=1,
        train_steps=20,
        eval_episodes=2,
        episode_seconds=5.0,  # 150 steps: what the report shows is the count, whatever the policy does
    )
    state = run(cfg)
    assert [k for k in state if not k.startswith("_")] == ["explore", "train", "eval", "report"]

    attempts = json.loads((tmp_path / "p" / "datasets" / "explore" / ATTEMPTS_FILE).read_text())
    assert state["explore"]["per_task"]["transport"] == {
        "kept": attempts["transport"]["kept"],
        "attempts": attempts["transport"]["attempts"],
    }
    assert attempts["transport"]["kept"] == state["explore"]["episodes"] == 1
    assert state["train"]["language"] is False  # one task, one instruction: trained without language

    info = json.loads((tmp_path / "p" / "eval" / "eval_info.json").read_text())
    [evaluated] = info["per_task"]
    successes = [bool(x) for x in evaluated["metrics"]["successes"]]
    assert len(successes) == 2
    [row] = task_rows(state)
    assert row == {
        "task": "transport",
        "collected": 1,
        "attempts": attempts["transport"]["attempts"],
        "successes": sum(successes),
        "episodes": 2,
    }
    report = (tmp_path / "p" / "report" / "report.md").read_text()
    assert report.startswith("# ScalingUp distillation: transport on so100 (quick preset)")
    line = next(r for r in report.splitlines() if r.startswith("| transport |"))
    assert f"({sum(successes)} / 2)" in line and f"(1 / {attempts['transport']['attempts']})" in line
    assert (tmp_path / "p" / "report" / "success.png").stat().st_size > 1000
    assert list((tmp_path / "p" / "report").glob("rollout_transport_*.mp4"))
    assert run(cfg) == json.loads((tmp_path / "p" / "pipeline_state.json").read_text())  # all done: kept
