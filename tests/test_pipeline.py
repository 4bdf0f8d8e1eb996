"""The whole JUICER loop at a tiny size: every stage runs through the real tools and the report appears."""

import json

import pytest

from lerobot_juicer.pipeline.loop import STAGES, PipelineConfig, PipelineEnvConfig, run


@pytest.mark.slow
@pytest.mark.timeout(1800)  # nine stages, four of them LeRobot subprocesses: ~8 min alone, more under load
def test_quick_pipeline_runs_end_to_end_and_resumes(tmp_path):
    cfg = PipelineConfig(
        env=PipelineEnvConfig(task="peg_in_hole"),
        preset="quick",
        output_dir=tmp_path / "p",
        demos=2,
        augment=2,
        train_steps=20,
        retrain_steps=20,
        eval_episodes=1,
        harvest_episodes=1,
        harvest_attempts=2,  # the one slot rolled out again after a failure
    )
    state = run(cfg)
    assert [name for name, _ in STAGES] == [k for k in state if not k.startswith("_")]
    assert state["demos"]["episodes"] == 2 and state["augment"]["episodes"] >= 1
    harvest = state["harvest"]
    assert harvest["rollouts"] == 2 or (harvest["rollouts"], harvest["episodes"]) == (1, 1)
    for stage in ("eval_1", "eval_2"):  # each evaluation's figure is lerobot-eval's, episode by episode
        info = json.loads((tmp_path / "p" / stage / "eval_info.json").read_text())
        per_episode = [bool(x) for task in info["per_task"] for x in task["metrics"]["successes"]]
        assert len(per_episode) == state[stage]["episodes"] == 1
        assert state[stage]["success"] == sum(per_episode) / len(per_episode)
    report = tmp_path / "p" / "report"
    assert (report / "report.md").read_text().startswith("# JUICER pipeline: peg_in_hole")
    assert (report / "success.png").stat().st_size > 1000 and (
        report / "composition.png"
    ).stat().st_size > 1000
    assert list(report.glob("rollout_*.mp4")), "the final policy's rollout videos are in the report"
    # A second run finds every stage done and repeats nothing.
    again = run(cfg)
    assert again == json.loads((tmp_path / "p" / "pipeline_state.json").read_text())
    assert again["train_1"]["stage_seconds"] == state["train_1"]["stage_seconds"]


def test_bad_preset_and_sizes_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="quick, paper"):
        PipelineConfig(preset="huge", output_dir=tmp_path)
    with pytest.raises(ValueError, match="--demos must be positive"):
        PipelineConfig(demos=0, output_dir=tmp_path)
    with pytest.raises(ValueError, match="so100"):
        PipelineEnvConfig(robot="ur10")
