"""`juicer-pipeline`: a recipe's whole loop in one command, resumable stage by stage, with a report.

    juicer-pipeline --env.task=peg_in_hole --preset=quick --output_dir=outputs/pipeline
    juicer-pipeline --recipe=scalingup --env.task=drawer --preset=quick

The recipes are in `recipes.py`'s registry; this module holds the stage machinery they share and the
default recipe, JUICER's:
demonstrations → automatic bottleneck annotation → augmentation → train `juicer_dp` (lerobot-train) →
evaluate (lerobot-eval) → harvest successful rollouts → retrain on everything → evaluate → report.
Each stage records its result in `<output_dir>/pipeline_state.json` when it completes; a rerun skips
completed stages and redoes an interrupted one from scratch, so killing the pipeline loses at most
the stage in flight.
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from lerobot_juicer.datagen.dataset.fingerprint import canonical, describe, differing_fields, flatten
from lerobot_juicer.errors import UserError
from lerobot_juicer.explore.llm.config import LLMConfig
from lerobot_juicer.explore.sampling import DEFAULT_SAMPLING, check_sampling
from lerobot_juicer.pipeline.recipes import DEFAULT_RECIPE, Recipe, env_of_world, get_recipe, load_presets
from lerobot_juicer.processes import run_child

logger = logging.getLogger(__name__)

STATE_FILE = "pipeline_state.json"


@dataclass(frozen=True)
class Preset:
    """Sizes of every stage; `quick` fits a 2-core CPU, `paper` is JUICER's scale for GPU users."""

    demos: int
    augment: int
    train_steps: int
    retrain_steps: int
    eval_episodes: int
    harvest_episodes: int
    batch_size: int
    obs_type: str
    image_size: int
    device: str
    policy_args: tuple[str, ...]
    retrain_from: str | None = None  # a stage whose checkpoint retraining starts from (None: from scratch)
    # lerobot-train's data-loader processes (0 loads in the training process).
    num_workers: int = 8
    # Every stage's episode length in seconds (demos, augmentation, rollouts, evaluation); None: the task's.
    episode_seconds: float | None = None
    # Rollouts the harvest tries per episode slot: None runs `harvest_episodes` rollouts and keeps the
    # successful ones; k rolls a slot out again after a failure, up to k times, so that nearer
    # `harvest_episodes` are kept (JUICER collects until it has its successes).
    harvest_attempts: int | None = None


# `quick` fits a 2-core CPU (its policy is `lerobot_juicer/configs/juicer_dp_quick.json`: clean-chunk
# prediction at a high learning rate, what a short CPU run fits, see docs/NOTES.md); `paper` is JUICER's scale.
PRESETS: dict[str, Preset] = load_presets(Preset, Path(__file__).with_name("presets.json"))
# preset -> task -> the sizes that differ for that task: `paper` on JUICER's furniture takes its data
# mixture (Table V: 50 demos, 50 kept rollouts, the TA & CI augmentation count) and its evaluation cap
# (1,000 steps at 10 Hz per assembled pair).
TASK_SIZES: dict[str, dict[str, dict]] = json.loads(Path(__file__).with_name("task_presets.json").read_text())
# The quick sizes seen through both cameras (64², one ResNet each) and the joints, without the part
# poses of `environment_state`: what a policy on a real arm could see.
PRESETS["quick_pixels"] = replace(
    PRESETS["quick"],
    obs_type="pixels_agent_pos",
    policy_args=tuple(a for a in PRESETS["quick"].policy_args if not a.startswith("--policy.cameras=")),
)


@dataclass
class PipelineEnvConfig:
    """The simulated task and arm (`--env.task`, `--env.robot`); the preset sets observations and sizes."""

    # juicer: an assembly task (peg_in_hole, one_leg, round_table, lamp, square_table); multitask: a
    # comma-separated list of them; scalingup: a tabletop domain (balance, catapult, transport, mailbox,
    # drawer), task or comma-separated list of one domain. None: the recipe's default.
    task: str | None = None
    # Robot (so100, so101, koch, panda).
    robot: str = "so100"
    # juicer, multitask: the furniture's threaded parts are screwed home, as in FurnitureSim and JUICER
    # (one_leg, round_table, lamp, square_table).
    screw: bool = False

    def __post_init__(self):
        from lerobot_juicer.envs.robot_catalog import get_robot

        get_robot(self.robot)  # an unknown name fails here, with the choices


def check_assembly_task(task: str, robot: str) -> None:
    """JUICER's tasks: the assembly world's; a tabletop name is pointed to the scalingup recipe."""
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig, JuicerTabletopEnvConfig

    hint = (
        "a tabletop task, which --recipe=juicer does not run: pass --recipe=scalingup for it, "
        "or an assembly task (one_leg, peg_in_hole)"
    )
    tasks = env_of_world(task, robot, JuicerAssemblyEnvConfig, JuicerTabletopEnvConfig, hint).task_names()
    if len(tasks) > 1:
        raise ValueError(
            f"--recipe=juicer trains one task; for one policy on {', '.join(tasks)} pass --recipe=multitask"
        )


# Size flags that must be positive (the others may be 0: that stage then makes nothing).
POSITIVE_SIZES = ("demos", "train_steps", "eval_episodes", "explore_episodes", "harvest_attempts")
# Flags every recipe reads.
SHARED_FLAGS = ("env", "preset", "seed")


@dataclass
class PipelineConfig:
    # Which loop: juicer (demos, augmentation, collect-and-infer on the assembly world), multitask (one
    # language-conditioned policy for several assembly tasks against one policy per task) or scalingup
    # (juicer-explore's data distilled into one language-conditioned policy per tabletop domain).
    recipe: str = DEFAULT_RECIPE
    env: PipelineEnvConfig = field(default_factory=PipelineEnvConfig)
    # quick (CPU, minutes; juicer's quick_pixels: the same through the cameras) or paper (the paper's
    # sizes, GPU).
    preset: str = "quick"
    # None: outputs/pipeline (juicer), outputs/multitask/<tasks> or outputs/scalingup/<task>.
    output_dir: Path | None = None
    seed: int = 0
    # Overrides of the preset's sizes (None keeps the preset's); each recipe takes its own.
    demos: int | None = None
    augment: int | None = None
    train_steps: int | None = None
    retrain_steps: int | None = None
    eval_episodes: int | None = None
    harvest_episodes: int | None = None
    # juicer: rollouts tried per harvest slot until one succeeds (None: one; every rollout counts).
    harvest_attempts: int | None = None
    # scalingup: successful episodes juicer-explore keeps per task.
    explore_episodes: int | None = None
    # Episodes' length in seconds (None: the preset's; juicer: every stage's, multitask and scalingup:
    # evaluation's).
    episode_seconds: float | None = None
    # scalingup: who plans juicer-explore's episodes (`--llm.*` as juicer-explore's; default the oracle).
    llm: LLMConfig = field(default_factory=LLMConfig)
    # scalingup: how juicer-explore's skills choose among feasible grasps and placements (diverse:
    # ScalingUp's random draws; canonical: a demonstrator's habits), as its `--sampling`.
    sampling: str = DEFAULT_SAMPLING
    # scalingup, multitask: juicer_dp's CLIP text encoder (a Hub id or a local folder); None keeps the
    # preset's.
    text_encoder: str | None = None
    # Start over instead of resuming from completed stages.
    restart: bool = False

    def __post_init__(self):
        recipe = self.recipe_spec()  # an unknown recipe fails while parsing, with the choices
        if self.env.task is None:
            self.env.task = recipe.default_task
        recipe.check_task(self.env.task, self.env.robot)
        check_sampling(self.sampling)
        for spec in fields(self):
            if spec.name in (*SHARED_FLAGS, *recipe.flags, "recipe", "output_dir", "restart"):
                continue
            default = spec.default if spec.default_factory is MISSING else spec.default_factory()
            if getattr(self, spec.name) != default:
                flag = f"--{spec.name}" + (".*" if spec.name == "llm" else "")
                raise ValueError(
                    f"{flag} does not apply to --recipe={self.recipe}; it takes "
                    f"{', '.join('--' + f + ('.*' if f == 'llm' else '') for f in recipe.flags)}"
                )
        for spec in fields(self.env):
            if (
                spec.name not in ("task", "robot", *recipe.env_flags)
                and getattr(self.env, spec.name) != spec.default
            ):
                raise ValueError(f"--env.{spec.name} does not apply to --recipe={self.recipe}")
        if self.output_dir is None:
            self.output_dir = Path(recipe.default_output_dir.format(task=self.env.task.replace(",", "+")))
        self.sizes()  # an unknown preset or a bad size fails while parsing, with its message

    def recipe_spec(self) -> Recipe:
        return get_recipe(self.recipe)

    def sizes(self, task: str | None = None):
        """The recipe's preset with `task`'s sizes (default `--env.task`'s) and this config's size flags
        applied."""
        presets = self.recipe_spec().presets
        if self.preset not in presets:
            raise ValueError(
                f"unknown preset {self.preset!r}; choose one of: {', '.join(presets)} (--recipe={self.recipe})"
            )
        preset = replace(
            presets[self.preset],
            **self.recipe_spec().task_sizes.get(self.preset, {}).get(task or self.env.task, {}),
        )
        overrides = {
            k: v for k, v in asdict(self).items() if k in preset.__dataclass_fields__ and v is not None
        }
        for k, v in overrides.items():
            if isinstance(v, int) and (v < 0 or (v == 0 and k in POSITIVE_SIZES)):
                raise ValueError(f"--{k} must be positive, got {v}")
        return replace(preset, **overrides)


@dataclass
class Context:
    cfg: PipelineConfig
    sizes: Any  # the recipe's preset, with the config's size flags applied
    out: Path
    state: dict = field(default_factory=dict)

    def path(self, *parts: str) -> Path:
        return self.out.joinpath(*parts)

    def env_config(self):
        from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

        return JuicerAssemblyEnvConfig(
            task=self.cfg.env.task,
            robot=self.cfg.env.robot,
            obs_type=self.sizes.obs_type,
            observation_height=self.sizes.image_size,
            observation_width=self.sizes.image_size,
            episode_seconds=self.sizes.episode_seconds,
            screw=self.cfg.env.screw,
        )

    def save(self) -> None:
        tmp = self.path(STATE_FILE + ".tmp")
        tmp.write_text(json.dumps(self.state, indent=1, default=str))
        tmp.replace(self.path(STATE_FILE))


def _dataset(ctx: Context, name: str) -> tuple[str, Path]:
    return f"local/{name}", ctx.path("datasets", name)


def stage_demos(ctx: Context) -> dict:
    from lerobot_juicer.datagen.dataset.config import DatasetConfig
    from lerobot_juicer.datagen.demos import DemosConfig, run

    repo_id, root = _dataset(ctx, "demos")
    report = run(
        DemosConfig(
            env=ctx.env_config(),
            dataset=DatasetConfig(repo_id=repo_id, root=root, num_episodes=ctx.sizes.demos),
            seed=ctx.cfg.seed,
            overwrite=True,
        )
    )
    return {"episodes": report.episodes_written, "success_rate": report.success_rate, "frames": report.frames}


def stage_annotate(ctx: Context) -> dict:
    from lerobot_juicer.datagen.annotation.flags import load_dataset, propose_bottlenecks, write_bottlenecks
    from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset

    repo_id, root = _dataset(ctx, "demos")
    dataset = load_dataset(repo_id, root)
    marks = propose_bottlenecks(dataset, env_from_dataset(root, obs_type="state"))
    write_bottlenecks(dataset, marks)
    return {"bottlenecks": sum(len(v) for v in marks.values())}


def stage_augment(ctx: Context) -> dict:
    from lerobot_juicer.datagen.augmentation.augment import AugmentConfig, run
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, DatasetRef

    if ctx.sizes.augment == 0:
        return {"episodes": 0}
    repo_id, root = _dataset(ctx, "augmented")
    report = run(
        AugmentConfig(
            input=DatasetRef(*_dataset(ctx, "demos")),
            dataset=DatasetConfig(repo_id=repo_id, root=root, num_episodes=ctx.sizes.augment),
            seed=ctx.cfg.seed,
            overwrite=True,
            max_attempts=2,
        )
    )
    return {
        "episodes": report.episodes_written,
        "acceptance": report.success_rate,
        "rejections": report.failure_reasons,
    }


PROVENANCE = ("sim_state", "source", "source_episode", "source_frame", "bottleneck")


def training_set(repo_id: str, root: Path, sources: list[Path], unread: tuple[str, ...] = PROVENANCE) -> None:
    """Write to `root` the training set of the generated datasets `sources`, merged in order with
    aggregate_datasets: each without the columns `unread` (default the provenance ones) first, so that
    datasets whose `sim_state` or bottleneck flags differ (other tasks, unflagged rollouts) merge.
    Policies never see those columns, and reading them costs LeRobot's data loader about a third of its
    time per sample."""
    from lerobot.datasets.dataset_tools import modify_features

    from lerobot_juicer.datagen.annotation.flags import load_dataset
    from lerobot_juicer.datagen.dataset.writer import merge

    scratch = root.with_name(root.name + "_parts")
    for path in (root, scratch):
        if path.exists():
            shutil.rmtree(path)
    copies = []
    for i, source in enumerate(sources):
        dataset = load_dataset(repo_id, source)
        drop = [c for c in unread if c in dataset.features]
        copy = scratch / str(i)
        if drop:
            modify_features(dataset, remove_features=drop, output_dir=copy, repo_id=repo_id)
        else:
            shutil.copytree(source, copy)
        copies.append(copy)
    merge(repo_id, copies, root)
    shutil.rmtree(scratch)


def _merge(ctx: Context, name: str, parts: list[str]) -> tuple[str, Path]:
    """The training set `name` of this pipeline's generated datasets `parts` (those that exist)."""
    repo_id, root = _dataset(ctx, name)
    training_set(repo_id, root, [r for r in (_dataset(ctx, p)[1] for p in parts) if r.exists()])
    return repo_id, root


def _lerobot(script: str, args: list[str], log: Path) -> None:
    """Run a LeRobot command; it never outlives the pipeline (`run_child`)."""
    exe = Path(sys.executable).with_name(script)
    code = run_child([str(exe), *args], log)
    if code != 0:
        tail = "".join(log.read_text().splitlines(keepends=True)[-30:])
        raise RuntimeError(f"{script} failed (exit {code}); last lines of {log}:\n{tail}")


def _train(ctx: Context, name: str, dataset: str, steps: int, init_from: str | None = None) -> dict:
    """lerobot-train on the merged data; `init_from` fine-tunes an earlier stage's checkpoint instead of
    starting from scratch (the CPU preset's retraining: far fewer steps to take in the new data)."""
    parts = ["demos", "augmented", "rollouts"] if name == "train_2" else ["demos", "augmented"]
    repo_id, root = _merge(ctx, dataset, parts)
    if init_from is None:
        policy = ["--policy.type=juicer_dp", *ctx.sizes.policy_args]
    else:
        policy = [f"--policy.path={ctx.state[init_from]['checkpoint']}"]
    return lerobot_train(ctx, name, repo_id, root, steps, policy)


def lerobot_train(ctx: Context, name: str, repo_id: str, root: Path, steps: int, policy: list[str]) -> dict:
    """lerobot-train of `policy` (its `--policy.*` flags) on a local dataset, into `<out>/<name>`."""
    out = ctx.path(name)
    if out.exists():
        shutil.rmtree(out)  # an interrupted run: lerobot-train refuses an existing output dir
    s = ctx.sizes
    args = [
        *policy,
        f"--policy.device={s.device}",
        "--policy.push_to_hub=false",
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={root}",
        f"--steps={steps}",
        f"--batch_size={s.batch_size}",
        f"--save_freq={steps}",
        "--log_freq=100",
        f"--num_workers={s.num_workers}",
        "--wandb.enable=false",
        f"--seed={ctx.cfg.seed}",
        f"--output_dir={out}",
        f"--job_name={name}",
    ]
    start = time.perf_counter()
    ctx.path("logs").mkdir(exist_ok=True)
    _lerobot("lerobot-train", args, ctx.path("logs", f"{name}.log"))
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(repo_id, root=root)
    return {
        "steps": steps,
        "seconds": time.perf_counter() - start,
        "episodes": meta.total_episodes,
        "frames": meta.total_frames,
        "checkpoint": str(out / "checkpoints" / "last" / "pretrained_model"),
    }


def env_flags(env_type: str, env, video_size: int | None = None) -> list[str]:
    """The `--env.*` flags that give lerobot-eval the env `env` (a `JuicerEnvConfig`) describes, its
    videos `video_size` pixels square (default the report's `VIDEO_SIZE`)."""
    from lerobot_juicer.pipeline.report import VIDEO_SIZE

    video_size = video_size or VIDEO_SIZE
    options = {}  # the task options the config sets (--env.screw, --env.clearance, --env.toy_split, …)
    for task in env.task_names():
        options.update(env.task_options(task))
    return [
        f"--env.type={env_type}",
        f"--env.task={env.task}",
        f"--env.robot={env.robot}",
        f"--env.obs_type={env.obs_type}",
        f"--env.observation_height={env.observation_height}",
        f"--env.observation_width={env.observation_width}",
        # The report's videos: the env renders them at this size, whatever the observations' size.
        f"--env.visualization_height={video_size}",
        f"--env.visualization_width={video_size}",
        *(f"--env.{name}={_flag(value)}" for name, value in sorted(options.items())),
        *([f"--env.episode_seconds={env.episode_seconds}"] if env.episode_seconds is not None else []),
    ]


def _flag(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def lerobot_eval(ctx: Context, name: str, policy: str, env: list[str], episodes: int, batch: int) -> dict:
    """lerobot-eval of the checkpoint `policy` on the env the `env` flags describe, `episodes` per task,
    into `<out>/<name>`; returns its `eval_info.json`."""
    out = ctx.path(name)
    if out.exists():
        shutil.rmtree(out)
    args = [
        f"--policy.path={policy}",
        f"--policy.device={ctx.sizes.device}",
        *env,
        f"--eval.n_episodes={episodes}",
        f"--eval.batch_size={batch}",
        "--eval.use_async_envs=false",
        f"--output_dir={out}",
        f"--seed={ctx.cfg.seed + 10_000}",
    ]
    ctx.path("logs").mkdir(exist_ok=True)
    _lerobot("lerobot-eval", args, ctx.path("logs", f"{name}.log"))
    return json.loads((out / "eval_info.json").read_text())


def per_task_results(ctx: Context, name: str, info: dict, tasks: list[str]) -> dict[str, dict]:
    """task -> its successes, episodes and first video in lerobot-eval's `info` of the stage `name`, which
    numbers a list's tasks in the env's order (`create_envs`)."""
    per_task = {}
    for row in info["per_task"]:
        successes = [bool(x) for x in row["metrics"]["successes"]]
        folder = ctx.path(name, "videos", f"{row['task_group']}_{row['task_id']}")
        videos = sorted(str(p) for p in folder.glob("*.mp4"))
        per_task[tasks[int(row["task_id"])]] = {
            "successes": sum(successes),
            "episodes": len(successes),
            "videos": videos[:1],
        }
    return per_task


def _evaluate(ctx: Context, name: str, train_stage: str) -> dict:
    n = ctx.sizes.eval_episodes
    policy = ctx.state[train_stage]["checkpoint"]
    info = lerobot_eval(ctx, name, policy, env_flags("juicer_assembly", ctx.env_config()), n, min(n, 5))
    videos = sorted(str(p) for p in ctx.path(name).rglob("*.mp4"))[:3]
    return {"success": info["overall"]["pc_success"] / 100.0, "episodes": n, "videos": videos}


def stage_harvest(ctx: Context) -> dict:
    from lerobot_juicer.datagen.dataset.config import DatasetConfig
    from lerobot_juicer.datagen.harvest.harvest import HarvestConfig, PolicyRef, run

    if ctx.sizes.harvest_episodes == 0:
        return {"episodes": 0}
    repo_id, root = _dataset(ctx, "rollouts")
    report = run(
        HarvestConfig(
            policy=PolicyRef(ctx.state["train_1"]["checkpoint"], ctx.sizes.device),
            env=ctx.env_config(),
            dataset=DatasetConfig(repo_id=repo_id, root=root, num_episodes=ctx.sizes.harvest_episodes),
            seed=ctx.cfg.seed + 20_000,
            overwrite=True,
            batch_size=min(5, ctx.sizes.harvest_episodes),
            max_attempts=ctx.sizes.harvest_attempts or 1,
        )
    )
    return {
        "episodes": report.episodes_written,
        "rollouts": report.attempts,
        "success_rate": report.success_rate,
    }


def stage_report(ctx: Context) -> dict:
    from lerobot_juicer.pipeline.report import write_report

    datasets = {name: _dataset(ctx, name) for name in ("demos", "augmented", "rollouts")}
    return {"report": str(write_report(ctx.out, ctx.state, asdict(ctx.cfg), asdict(ctx.sizes), datasets))}


STAGES: list[tuple[str, Callable[[Context], dict]]] = [
    ("demos", stage_demos),
    ("annotate", stage_annotate),
    ("augment", stage_augment),
    ("train_1", lambda ctx: _train(ctx, "train_1", "round1", ctx.sizes.train_steps)),
    ("eval_1", lambda ctx: _evaluate(ctx, "eval_1", "train_1")),
    ("harvest", stage_harvest),
    (
        "train_2",
        lambda ctx: _train(ctx, "train_2", "round2", ctx.sizes.retrain_steps, ctx.sizes.retrain_from),
    ),
    ("eval_2", lambda ctx: _evaluate(ctx, "eval_2", "train_2")),
    ("report", stage_report),
]


def _summary(state: dict) -> str:
    return (
        f"success: {100 * state['eval_1']['success']:.0f}% after round 1, "
        f"{100 * state['eval_2']['success']:.0f}% after collect-and-infer; report at {state['report']['report']}"
    )


JUICER = Recipe(
    name="juicer",
    description="JUICER: demos, augmentation, train, evaluate, collect-and-infer, retrain (assembly world)",
    stages=STAGES,
    presets=PRESETS,
    task_sizes=TASK_SIZES,
    default_task="peg_in_hole",
    check_task=check_assembly_task,
    flags=(
        "demos",
        "augment",
        "train_steps",
        "retrain_steps",
        "eval_episodes",
        "harvest_episodes",
        "harvest_attempts",
        "episode_seconds",
    ),
    env_flags=("screw",),
    default_output_dir="outputs/pipeline",
    summary=_summary,
)


class ConfigChangedError(UserError):
    """A rerun asked to resume a pipeline folder started with another config."""


def config_record(cfg: PipelineConfig) -> dict:
    """What a pipeline's results depend on: the flags its recipe reads (an API key left out), not where
    it runs or whether it restarts, and the stage sizes they resolve to. A rerun resumes only when this
    is equal. The default recipe's record does not name it, as before there were recipes."""
    recipe = cfg.recipe_spec()
    kept = (*SHARED_FLAGS, *recipe.flags) + (() if recipe.name == DEFAULT_RECIPE else ("recipe",))
    values = asdict(cfg)
    if "llm" in values:
        values["llm"]["api_key"] = "<redacted>" if values["llm"]["api_key"] else None
    record = canonical({k: v for k, v in values.items() if k in kept})
    return {**record, "sizes": canonical(cfg.sizes())}


def resume_differences(old: dict, new: dict) -> list[str]:
    """Dotted names where a folder's record `old` and this run's `new` differ. A leaf `old` lacks is no
    difference when `new` leaves it off (None or false): the folder's run had no such option to set."""
    old_leaves, new_leaves = flatten(old), flatten(new)
    return [
        k
        for k in differing_fields(old, new)
        if k in old_leaves or not (new_leaves.get(k) is None or new_leaves.get(k) is False)
    ]


def run(cfg: PipelineConfig) -> dict:
    recipe = cfg.recipe_spec()
    sizes = cfg.sizes()
    out = Path(cfg.output_dir)
    if cfg.restart and out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = Context(cfg, sizes, out)
    state_path = out / STATE_FILE
    config = config_record(cfg)
    if state_path.exists():
        ctx.state = json.loads(state_path.read_text())
        differences = resume_differences(ctx.state.get("_config", {}), config)
        if differences:
            raise ConfigChangedError(
                f"cannot resume the pipeline in {out}: it was started with a different config (differs: "
                f"{describe(differences)}); pass --restart=true to start over, or use another --output_dir"
            )
    ctx.state["_config"] = config
    for name, stage in recipe.stages:
        run_stage(ctx, name, stage)
    return ctx.state


def run_stage(ctx: Context, name: str, stage: Callable[[Context], dict], label: str | None = None) -> dict:
    """`stage(ctx)`'s result, recorded as `name` in `ctx.state` and saved with its time, unless a
    completed run recorded it before; logged as `[label]` (default `name`)."""
    label = label or name
    if name in ctx.state:
        logger.info("[%s] done earlier, skipped", label)
        return ctx.state[name]
    logger.info("[%s] running", label)
    start = time.perf_counter()
    result = stage(ctx)
    result["stage_seconds"] = round(time.perf_counter() - start, 1)
    ctx.state[name] = result
    ctx.save()
    logger.info(
        "[%s] done in %.0f s: %s",
        label,
        result["stage_seconds"],
        {k: v for k, v in result.items() if k not in ("videos", "rejections")},
    )
    return result
