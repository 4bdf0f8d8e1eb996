"""The scalingup recipe at a tiny size: juicer-explore → lerobot-train → lerobot-eval (with each task's own
instruction, then with the next task's) → report, through the real tools, and the report's per-task table is
the evaluation's and the exploration's own counts."""

import json

import pytest

from lerobot_juicer.explore.command import ATTEMPTS_FILE
from lerobot_juicer.pipeline.loop import PipelineConfig, PipelineEnvConfig, run
from lerobot_juicer.pipeline.scalingup import language_following_score
from lerobot_juicer.pipeline.scalingup_report import task_rows


def test_language_following_score_is_the_mean_gap_in_points():
    right = {"a": {"successes": 3, "episodes": 4}, "b": {"successes": 2, "episodes": 2}}
    other = {"a": {"successes": 1, "episodes": 4}, "b": {"successes": 2, "episodes": 2}}
    assert language_following_score(right, other) == 25.0  # (75 - 25 + 100 - 100) / 2
    assert language_following_score(other, right) == -25.0  # following the wrong task's words scores below 0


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
    assert [k for k in state if not k.startswith("_")] == ["explore", "train", "eval", "language", "report"]
    assert state["language"]["skipped"] == "the distilled policy is not language-conditioned"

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


@pytest.mark.slow
@pytest.mark.timeout(1800)  # two explored episodes, three LeRobot subprocesses: ~5 min alone, more under load
def test_a_multi_task_domain_trains_with_language_and_measures_language_following(tmp_path):
    from tests.policies.conftest import write_tiny_clip

    tasks = ["drawer_crayon_box_top", "drawer_horse_toy_bottom"]
    cfg = PipelineConfig(
        recipe="scalingup",
        env=PipelineEnvConfig(task=",".join(tasks)),
        output_dir=tmp_path / "p",
        explore_episodes=1,
        train_steps=20,
        eval_episodes=2,
        episode_seconds=3.0,
        text_encoder=str(write_tiny_clip(tmp_path / "clip")),
    )
    state = run(cfg)
    assert state["train"]["language"] is True and len(state["train"]["instructions"]) == 2

    language = state["language"]
    for i, task in enumerate(tasks):
        assert language["per_task"][task]["described_as"] == tasks[1 - i]
    info = json.loads((tmp_path / "p" / "eval_other_instruction" / "eval_info.json").read_text())
    counts = {tasks[int(r["task_id"])]: sum(map(bool, r["metrics"]["successes"])) for r in info["per_task"]}
    assert {t: r["successes"] for t, r in language["per_task"].items()} == counts
    assert language["score"] == language_following_score(state["eval"]["per_task"], language["per_task"])
    log = (tmp_path / "p" / "logs" / "eval_other_instruction.log").read_text()
    assert "'instruction_shift': 1" in log  # lerobot-eval's own config dump: the env it built was shifted

    report = (tmp_path / "p" / "report" / "report.md").read_text()
    assert f"**Language following: {language['score']:+.1f} points**" in report
    line = next(r for r in report.splitlines() if r.startswith(f"| {tasks[0]} |"))
    assert f"({counts[tasks[0]]} / 2) ({tasks[1]}) |" in line
