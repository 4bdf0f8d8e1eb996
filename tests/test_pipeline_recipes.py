"""`juicer-pipeline --recipe`: the registry, which tasks and flags each recipe takes, and its resume record."""

import sys

import pytest

from lerobot_juicer.pipeline.loop import PipelineConfig, PipelineEnvConfig, config_record, resume_differences
from lerobot_juicer.pipeline.recipes import RECIPES, check_text_encoder, get_recipe
from lerobot_juicer.pipeline.scalingup import unseen_instructions_warning
from lerobot_juicer.policies.juicer_dp.language_juicer_dp import TextEncoderUnavailableError
from lerobot_juicer.scripts.juicer_pipeline import main


def _one_line_exit(monkeypatch, *args: str) -> str:
    monkeypatch.setattr(sys, "argv", ["juicer-pipeline", *args])
    with pytest.raises(SystemExit) as error:
        main()
    message = str(error.value)
    assert "\n" not in message and message.startswith("juicer-pipeline: ")
    return message


def test_an_unknown_recipe_is_one_line_listing_the_choices(monkeypatch):
    message = _one_line_exit(monkeypatch, "--recipe=dagger")
    assert message == "juicer-pipeline: unknown recipe 'dagger'; choose one of: juicer, scalingup, multitask"
    assert list(RECIPES) == ["juicer", "scalingup", "multitask"]
    assert [name for name, _ in get_recipe("scalingup").stages] == [
        "explore",
        "train",
        "eval",
        "language",
        "report",
    ]


def test_each_recipe_points_the_others_tasks_to_it(monkeypatch):
    message = _one_line_exit(monkeypatch, "--env.task=drawer")
    assert "--env.task=drawer is a tabletop task" in message and "--recipe=scalingup" in message
    message = _one_line_exit(monkeypatch, "--recipe=scalingup", "--env.task=peg_in_hole")
    assert "--env.task=peg_in_hole is an assembly task" in message and "--recipe=juicer" in message
    with pytest.raises(ValueError, match="choose from: balance, catapult, drawer, mailbox, transport"):
        PipelineConfig(recipe="scalingup", env=PipelineEnvConfig(task="drawers"))  # a typo: the domains
    with pytest.raises(ValueError, match="one_leg"):
        PipelineConfig(env=PipelineEnvConfig(task="peg"))
    with pytest.raises(ValueError, match="spans the domains balance, transport"):
        PipelineConfig(recipe="scalingup", env=PipelineEnvConfig(task="balance,transport"))


def test_each_recipe_has_its_default_task_output_and_sizes():
    juicer = PipelineConfig()
    assert (juicer.env.task, str(juicer.output_dir)) == ("peg_in_hole", "outputs/pipeline")
    scalingup = PipelineConfig(recipe="scalingup", explore_episodes=3)
    assert (scalingup.env.task, str(scalingup.output_dir)) == ("drawer", "outputs/scalingup/drawer")
    sizes = scalingup.sizes()
    assert (sizes.explore_episodes, sizes.obs_type) == (3, "state")
    # drawer's evaluation episodes are longer than the other domains' at the quick preset; a flag still wins.
    assert sizes.episode_seconds == 60.0
    assert (
        PipelineConfig(recipe="scalingup", env=PipelineEnvConfig(task="transport")).sizes().episode_seconds
        == 40.0
    )
    assert PipelineConfig(recipe="scalingup", episode_seconds=20.0).sizes().episode_seconds == 20.0
    paper = PipelineConfig(recipe="scalingup", preset="paper", text_encoder="/models/clip").sizes()
    assert (paper.obs_type, paper.image_height, paper.image_width) == ("pixels_agent_pos", 160, 240)
    assert "--policy.cameras=[front,wrist]" in paper.policy_args and paper.text_encoder == "/models/clip"
    with pytest.raises(ValueError, match="--explore_episodes must be positive"):
        PipelineConfig(recipe="scalingup", explore_episodes=0)
    with pytest.raises(
        ValueError, match=r"unknown preset 'quick_pixels'; choose one of: quick, paper \(--recipe=sc"
    ):
        PipelineConfig(recipe="scalingup", preset="quick_pixels")


def test_a_flag_of_the_other_recipe_is_refused_naming_this_ones(monkeypatch):
    message = _one_line_exit(monkeypatch, "--recipe=scalingup", "--demos=4")
    assert "--demos does not apply to --recipe=scalingup; it takes --explore_episodes" in message
    message = _one_line_exit(monkeypatch, "--llm.backend=openai", "--llm.model_id=m")
    assert "--llm.* does not apply to --recipe=juicer" in message
    message = _one_line_exit(monkeypatch, "--sampling=canonical")
    assert "--sampling does not apply to --recipe=juicer" in message
    message = _one_line_exit(monkeypatch, "--recipe=scalingup", "--sampling=tidy")
    assert "unknown --sampling='tidy'; choose one of: diverse (" in message and "canonical (" in message


def test_resume_records_hold_the_recipes_flags_and_no_api_key():
    juicer = config_record(PipelineConfig())
    # The default recipe's record does not name the recipe: folders from before recipes still resume.
    assert set(juicer) == {
        "env", "preset", "seed", "demos", "augment", "train_steps", "retrain_steps", "eval_episodes",
        "harvest_episodes", "harvest_attempts", "episode_seconds", "sizes",
    }  # fmt: skip
    # A folder whose record lacks an option this run leaves off resumes; one this run turns on does not.
    older = {k: v for k, v in juicer.items() if k not in ("episode_seconds", "harvest_attempts")}
    older["env"] = {k: v for k, v in juicer["env"].items() if k != "screw"}
    older["sizes"] = {k: v for k, v in juicer["sizes"].items() if k != "harvest_attempts"}
    assert resume_differences(older, juicer) == []
    collect = config_record(PipelineConfig(harvest_attempts=5))
    assert resume_differences(older, collect) == ["harvest_attempts", "sizes.harvest_attempts"]
    screwed = config_record(PipelineConfig(env=PipelineEnvConfig(screw=True), episode_seconds=30.0))
    assert resume_differences(older, screwed) == ["env.screw", "episode_seconds", "sizes.episode_seconds"]
    cfg = PipelineConfig(recipe="scalingup", env=PipelineEnvConfig(task="transport"))
    cfg.llm.api_key = "sk-secret"
    record = config_record(cfg)
    assert record["recipe"] == "scalingup" and record["llm"]["api_key"] == "<redacted>"
    assert "sk-secret" not in str(record) and cfg.llm.api_key == "sk-secret"
    assert "demos" not in record and record["env"]["task"] == "transport"


def test_evaluation_tasks_the_policy_never_saw_are_named():
    seen = ["move the horse toy into the top drawer"]
    env = {
        "drawer_horse_toy_top": "move the horse toy into the top drawer",
        "drawer_horse_toy_bottom": "move the horse toy into the bottom drawer",
    }
    warning = unseen_instructions_warning(seen, env)
    assert "1 of the 2 evaluated tasks" in warning
    assert "drawer_horse_toy_bottom ('move the horse toy into the bottom drawer')" in warning
    assert "drawer_horse_toy_top" not in warning
    assert unseen_instructions_warning(list(env.values()), env) is None


def test_a_text_encoder_that_cannot_load_is_named_before_exploring(tmp_path):
    missing = tmp_path / "no_clip"
    with pytest.raises(TextEncoderUnavailableError, match="does not exist") as error:
        check_text_encoder(str(missing))
    assert "\n" not in str(error.value) and "--text_encoder=<local dir>" in str(error.value)


def test_the_paper_preset_takes_juicers_sizes_and_horizon_per_furniture_task():
    from lerobot_juicer.pipeline.loop import PRESETS, Context, env_flags

    # JUICER's Table V mixture (50 demos, 50 rollouts, the TA & CI augmentation count) and its evaluation
    # cap of 1,000 steps at 10 Hz per assembled pair.
    expected = {
        "one_leg": (50, 150, 50, 100.0),
        "round_table": (50, 700, 50, 200.0),
        "lamp": (50, 200, 50, 200.0),
        "square_table": (50, 400, 50, 400.0),
    }
    for task, sizes in expected.items():
        paper = PipelineConfig(preset="paper", env=PipelineEnvConfig(task=task)).sizes()
        assert (paper.demos, paper.augment, paper.harvest_episodes, paper.episode_seconds) == sizes
    generic = PipelineConfig(preset="paper").sizes()  # peg_in_hole is not JUICER's: the generic sizes
    assert generic == PRESETS["paper"] and generic.episode_seconds is None
    # A size flag still wins over the task's size; the quick preset keeps the task's own episode length.
    cfg = PipelineConfig(preset="paper", env=PipelineEnvConfig(task="one_leg", screw=True), augment=7)
    assert (cfg.sizes().augment, cfg.sizes().episode_seconds) == (7, 100.0)
    assert PipelineConfig(env=PipelineEnvConfig(task="one_leg")).sizes().episode_seconds is None
    # Every stage's env, lerobot-eval's included, is the screwed task with JUICER's horizon.
    env = Context(cfg, cfg.sizes(), cfg.output_dir).env_config()
    assert env.screw and env.max_episode_steps == 100 * env.fps
    flags = env_flags("juicer_assembly", env)
    assert "--env.screw=true" in flags and "--env.episode_seconds=100.0" in flags
    assert f"--env.clearance={env.clearance}" in flags
    assert config_record(cfg)["env"]["screw"] is True  # a resumed folder must have been screwed too


def test_screwing_is_refused_by_the_tabletop_recipe():
    with pytest.raises(ValueError, match="--env.screw does not apply to --recipe=scalingup"):
        PipelineConfig(recipe="scalingup", env=PipelineEnvConfig(task="drawer", screw=True))
