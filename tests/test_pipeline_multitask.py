"""`juicer-pipeline --recipe=multitask`: which task lists and sizes it takes, and the whole loop at a tiny
size through the real tools (per-task data, one language-conditioned policy, one policy per task, a report)."""

import json

import pytest

from lerobot_juicer.pipeline.loop import Context, PipelineConfig, PipelineEnvConfig, env_flags, run
from lerobot_juicer.pipeline.multitask import MULTITASK, eval_env, task_context
from lerobot_juicer.pipeline.multitask_report import task_rows


def test_the_recipe_takes_a_list_of_assembly_tasks_and_points_other_names_elsewhere():
    with pytest.raises(ValueError, match="got only one_leg: pass a comma-separated list.*--recipe=juicer"):
        PipelineConfig(recipe="multitask", env=PipelineEnvConfig(task="one_leg"))
    with pytest.raises(ValueError, match="tabletop task.*--recipe=scalingup"):
        PipelineConfig(recipe="multitask", env=PipelineEnvConfig(task="drawer"))
    with pytest.raises(ValueError, match="more than once"):
        PipelineConfig(recipe="multitask", env=PipelineEnvConfig(task="lamp,lamp"))
    with pytest.raises(ValueError, match="unknown task 'lampp'; choose one of: "):
        PipelineConfig(recipe="multitask", env=PipelineEnvConfig(task="one_leg,lampp"))
    with pytest.raises(ValueError, match="for one policy on one_leg, lamp pass --recipe=multitask"):
        PipelineConfig(env=PipelineEnvConfig(task="one_leg,lamp"))
    with pytest.raises(ValueError, match="--harvest_episodes does not apply to --recipe=multitask"):
        PipelineConfig(recipe="multitask", harvest_episodes=3)
    cfg = PipelineConfig(recipe="multitask")
    assert cfg.env.task == MULTITASK.default_task == "one_leg,round_table,lamp"
    assert str(cfg.output_dir) == "outputs/multitask/one_leg+round_table+lamp"


def test_each_tasks_data_takes_its_own_sizes_and_evaluation_the_lists():
    cfg = PipelineConfig(
        recipe="multitask", preset="paper", env=PipelineEnvConfig(task="one_leg,lamp"), episode_seconds=30.0
    )
    ctx = Context(cfg, cfg.sizes(), cfg.output_dir)
    # JUICER's per-task data sizes and horizons for the data; --episode_seconds is evaluation's alone.
    one_leg, lamp = (task_context(ctx, t).sizes for t in ("one_leg", "lamp"))
    assert (one_leg.demos, one_leg.augment, one_leg.episode_seconds) == (50, 150, 100.0)
    assert (lamp.demos, lamp.augment, lamp.episode_seconds) == (50, 200, 200.0)
    lamp_eval = eval_env(ctx, "lamp")
    assert lamp_eval.max_episode_steps == 30 * lamp_eval.fps
    assert "--env.episode_seconds=30.0" in env_flags("juicer_assembly", ctx.env_config())
    assert ctx.env_config().obs_type == "pixels_agent_pos"  # the tasks' part poses differ in size
    quick = PipelineConfig(recipe="multitask", env=PipelineEnvConfig(task="one_leg,lamp"), demos=3)
    sub = task_context(Context(quick, quick.sizes(), quick.output_dir), "lamp")
    assert (sub.sizes.demos, sub.sizes.episode_seconds) == (3, None)


@pytest.mark.slow
@pytest.mark.timeout(2400)  # eight LeRobot subprocesses and four scripted episodes: ~7 min alone
def test_multitask_recipe_runs_end_to_end_and_reports_both_arms(tmp_path):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from lerobot_juicer.envs.tasks import get_task_class
    from lerobot_juicer.policies.juicer_dp.processor_juicer_dp import canonical_task
    from tests.policies.conftest import write_tiny_clip

    clip = write_tiny_clip(tmp_path / "clip")
    tasks = ["peg_in_hole", "one_leg"]
    cfg = PipelineConfig(
        recipe="multitask",
        env=PipelineEnvConfig(task=",".join(tasks)),
        output_dir=tmp_path / "p",
        demos=1,
        augment=1,
        train_steps=20,
        eval_episodes=1,
        episode_seconds=3.0,  # evaluation's only: the demonstrations run each task's own horizon
        text_encoder=str(clip),
    )
    state = run(cfg)
    out = tmp_path / "p"
    assert [k for k in state if not k.startswith("_")] == ["data", "train", "eval", "single", "report"]

    # One training set of every task's demonstrations and augmentations, each frame with its instruction.
    data = state["data"]["per_task"]
    per_task_episodes = {t: data[t]["demos"]["episodes"] + data[t]["augment"]["episodes"] for t in tasks}
    assert all(data[t]["demos"]["episodes"] == 1 for t in tasks)
    meta = LeRobotDatasetMetadata("local/train", root=out / "datasets" / "train")
    assert meta.total_episodes == state["train"]["episodes"] == sum(per_task_episodes.values())
    instructions = {canonical_task(get_task_class(t)().description) for t in tasks}
    assert set(state["train"]["instructions"]) == instructions and len(instructions) == 2
    assert "sim_state" not in meta.features and "observation.environment_state" not in meta.features
    assert {"observation.images.front", "observation.images.wrist"} <= set(meta.features)
    multi = PreTrainedConfig.from_pretrained(state["train"]["checkpoint"])
    assert multi.use_language and multi.text_encoder == str(clip)

    # Per task, lerobot-eval's own episodes, for the multi-task policy and the task's own.
    info = json.loads((out / "eval" / "eval_info.json").read_text())
    assert [int(row["task_id"]) for row in info["per_task"]] == [0, 1]
    single = state["single"]
    assert single["steps_per_task"] == 10  # equal total steps: 20 split over two tasks
    for task in tasks:
        assert state["eval"]["per_task"][task]["episodes"] == 1
        own = single["per_task"][task]
        assert own["train"]["steps"] == 10 and own["train"]["episodes"] == per_task_episodes[task]
        assert not PreTrainedConfig.from_pretrained(own["train"]["checkpoint"]).use_language
        own_info = json.loads((out / "tasks" / task / "single_eval" / "eval_info.json").read_text())
        [row] = own_info["per_task"]
        assert own["eval"]["successes"] == sum(bool(x) for x in row["metrics"]["successes"])
        assert own["eval"]["episodes"] == len(row["metrics"]["successes"]) == 1

    rows = {r["task"]: r for r in task_rows(state)}
    report = (out / "report" / "report.md").read_text()
    assert report.startswith("# JUICER multi-task: peg_in_hole,one_leg on so100 (quick preset)")
    for task in tasks:
        line = next(r for r in report.splitlines() if r.startswith(f"| {task} |"))
        assert line.count("(") == 3 and f"({rows[task]['single'][0]} / 1)" in line
        assert list((out / "report").glob(f"rollout_{task}_*.mp4"))
    assert (out / "report" / "success.png").stat().st_size > 1000
    # Everything done: a rerun repeats nothing.
    assert run(cfg) == json.loads((out / "pipeline_state.json").read_text())
