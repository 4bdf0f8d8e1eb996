"""`juicer-pipeline --recipe=scalingup`: ScalingUp's distillation, one language-conditioned policy per domain.

    juicer-pipeline --recipe=scalingup --env.task=drawer --preset=quick

juicer-explore (the oracle planner with verify & retry by default; `--llm.*` as juicer-explore's) keeps
`explore_episodes` successful episodes of every task of the domain → lerobot-train of one multi-task
`juicer_dp` on all of them, conditioned on each episode's instruction (state-only in `quick`; the
front and wrist cameras and the joints at the paper's sizes in `paper`) → lerobot-eval, which runs
every task of the domain `eval_episodes` times → a report that sets each task's success under the
policy that collected the data (its kept / attempted episodes) beside the distilled policy's.

A domain of one task (balance, transport, mailbox) trains without language, as the paper's single-task
policies; a domain whose explored data holds several instructions trains with them.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, replace
from pathlib import Path

from lerobot_juicer.pipeline.loop import (
    PROVENANCE,
    Context,
    env_flags,
    lerobot_eval,
    lerobot_train,
    per_task_results,
    training_set,
)
from lerobot_juicer.pipeline.recipes import Recipe, check_text_encoder, env_of_world, load_presets

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ScalingUpPreset:
    """Sizes of every stage; `quick` fits a 2-core CPU, `paper` is ScalingUp's scale for GPU users."""

    explore_episodes: int  # successful episodes kept per task
    train_steps: int
    eval_episodes: int  # per task
    batch_size: int
    obs_type: str
    image_height: int
    image_width: int
    device: str
    policy_args: tuple[str, ...]
    # juicer_dp's CLIP text tower (`--text_encoder` overrides it).
    text_encoder: str
    # Seeds juicer-explore tries per kept episode before counting it failed.
    explore_attempts: int = 3
    explore_workers: int = 1
    eval_batch_size: int = 5
    num_workers: int = 2  # lerobot-train's data-loader processes
    # Evaluation episodes' length in seconds; None: each task's own (ScalingUp's max_time).
    episode_seconds: float | None = None
    # Side of lerobot-eval's videos in pixels: it renders 10 episodes per task whatever their number, and
    # on a CPU (software rendering) a 224 px frame costs about 5 times a simulation step.
    video_size: int = 224


PRESETS: dict[str, ScalingUpPreset] = load_presets(
    ScalingUpPreset, Path(__file__).with_name("scalingup_presets.json")
)
# preset -> `--env.task` -> sizes that differ from the preset's (size flags still override them). A
# drawer task opens a drawer, places the object and closes it: its evaluation episodes get the time most
# of the oracle's kept episodes need, not the quick preset's 40 s.
TASK_SIZES: dict[str, dict[str, dict]] = {"quick": {"drawer": {"episode_seconds": 60.0}}}


def check_tabletop_task(task: str, robot: str) -> None:
    """ScalingUp's tasks: the tabletop world's, of one domain; an assembly name is pointed to juicer."""
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig, JuicerTabletopEnvConfig
    from lerobot_juicer.envs.tasks import get_task_class

    hint = (
        "an assembly task, which --recipe=scalingup does not run: pass --recipe=juicer for it, "
        "or a tabletop domain (balance, catapult, transport, mailbox, drawer)"
    )
    tasks = env_of_world(task, robot, JuicerTabletopEnvConfig, JuicerAssemblyEnvConfig, hint).task_names()
    domains = sorted({get_task_class(t).domain for t in tasks})
    if len(domains) > 1:
        raise ValueError(
            f"--env.task={task} spans the domains {', '.join(domains)}; distil one domain at a time"
        )


# ---------------------------------------------------------------- helpers
def tabletop_env(ctx: Context):
    from lerobot_juicer.envs.configs import JuicerTabletopEnvConfig

    s = ctx.sizes
    return JuicerTabletopEnvConfig(
        task=ctx.cfg.env.task,
        robot=ctx.cfg.env.robot,
        obs_type=s.obs_type,
        observation_height=s.image_height,
        observation_width=s.image_width,
        episode_seconds=s.episode_seconds,
    )


def instructions_of(tasks: list[str]) -> dict[str, str]:
    """task -> its instruction, as juicer_dp reads it (canonical form)."""
    from lerobot_juicer.envs.tasks import get_task_class
    from lerobot_juicer.policies.juicer_dp.processor_juicer_dp import canonical_task

    return {t: canonical_task(get_task_class(t).instruction) for t in tasks}


def unseen_instructions_warning(known: list[str], env_instructions: dict[str, str]) -> str | None:
    """The warning for evaluation tasks whose instructions the policy was not trained on, or None."""
    unseen = {t: i for t, i in env_instructions.items() if i not in set(known)}
    if not unseen:
        return None
    listed = "; ".join(f"{t} ({i!r})" for t, i in unseen.items())
    return (
        f"the distilled policy never saw the instruction of {len(unseen)} of the {len(env_instructions)} "
        f"evaluated tasks: {listed}; their success measures a guess (explore more episodes of them: "
        "--explore_episodes, or another --llm)"
    )


def _training_copy(source: Path, root: Path, repo_id: str) -> None:
    """The explored dataset without the columns juicer_dp does not read: the provenance ones and the
    sub-task labels (it conditions on each frame's `task`). Reading the label columns nearly doubles
    LeRobot's time per sample (36 against 20 ms, measured on a transport episode)."""
    from lerobot.datasets import LANGUAGE_EVENTS, LANGUAGE_PERSISTENT

    training_set(repo_id, root, [source], unread=(*PROVENANCE, LANGUAGE_PERSISTENT, LANGUAGE_EVENTS))


# ---------------------------------------------------------------- stages
def stage_explore(ctx: Context) -> dict:
    from lerobot_juicer.datagen.dataset.config import DatasetConfig
    from lerobot_juicer.explore.command import ATTEMPTS_FILE, ExploreCommandConfig
    from lerobot_juicer.explore.command import run as explore

    s, root = ctx.sizes, ctx.path("datasets", "explore")
    env = tabletop_env(ctx)
    tasks = env.task_names()
    if len(tasks) > 1:  # a multi-task policy needs its text encoder
        check_text_encoder(s.text_encoder)
    report = explore(
        ExploreCommandConfig(
            env=env,
            llm=ctx.cfg.llm,
            sampling=ctx.cfg.sampling,
            dataset=DatasetConfig(repo_id="local/explore", root=root, num_episodes=s.explore_episodes),
            seed=ctx.cfg.seed,
            overwrite=True,
            max_attempts=s.explore_attempts,
            num_workers=s.explore_workers,
        )
    )
    counts = json.loads((root / ATTEMPTS_FILE).read_text()) if (root / ATTEMPTS_FILE).exists() else {}
    per_task = {
        t: {"kept": counts.get(t, {}).get("kept", 0), "attempts": counts.get(t, {}).get("attempts", 0)}
        for t in tasks
    }
    missing = [t for t, c in per_task.items() if c["kept"] == 0]
    if missing:
        logger.warning(
            "juicer-explore kept no episode of %s: the distilled policy will not see their instructions",
            ", ".join(f"{t} (0 of {per_task[t]['attempts']} attempts)" for t in missing),
        )
    return {
        "episodes": report.episodes_written,
        "attempts": report.attempts,
        "frames": report.frames,
        "planner": ctx.cfg.llm.backend,
        "per_task": per_task,
    }


def stage_train(ctx: Context) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from lerobot_juicer.policies.juicer_dp.language_juicer_dp import (
        dataset_instructions,
        dataset_instructions_warning,
    )

    if not ctx.state["explore"]["episodes"]:
        raise RuntimeError("juicer-explore kept no episode of any task: there is nothing to distil")
    repo_id, root = "local/train", ctx.path("datasets", "train")
    _training_copy(ctx.path("datasets", "explore"), root, repo_id)
    instructions = dataset_instructions(LeRobotDatasetMetadata(repo_id, root=root))
    # One instruction conditions nothing: the policy then trains without language, as the paper's
    # single-task ones; none at all is named (a dataset recorded without tasks).
    language = len(instructions) > 1
    if not instructions:
        logger.warning("%s", dataset_instructions_warning(LeRobotDatasetMetadata(repo_id, root=root), []))
    policy = [
        "--policy.type=juicer_dp",
        *ctx.sizes.policy_args,
        f"--policy.use_language={str(language).lower()}",
        *([f"--policy.text_encoder={ctx.sizes.text_encoder}"] if language else []),
    ]
    result = lerobot_train(ctx, "train", repo_id, root, ctx.sizes.train_steps, policy)
    return {**result, "language": language, "instructions": instructions}


def stage_eval(ctx: Context) -> dict:
    env = tabletop_env(ctx)
    tasks = env.task_names()
    trained = ctx.state["train"]
    if trained["language"] or len(tasks) > 1:
        warning = unseen_instructions_warning(trained["instructions"], instructions_of(tasks))
        if warning:
            logger.warning("%s", warning)
    flags = env_flags("juicer_tabletop", env, ctx.sizes.video_size)
    n = ctx.sizes.eval_episodes
    info = lerobot_eval(ctx, "eval", trained["checkpoint"], flags, n, min(n, ctx.sizes.eval_batch_size))
    per_task = per_task_results(ctx, "eval", info, tasks)
    return {"success": info["overall"]["pc_success"] / 100.0, "episodes": n, "per_task": per_task}


def stage_language(ctx: Context) -> dict:
    """Language following: lerobot-eval of the distilled policy with every task described by the next
    task's instruction (`--env.instruction_shift=1`), success still judged by the task's own check. A
    policy that follows its instruction does the other task and fails; one that ignores it does not.
    The score is the mean over tasks of the success with the right instruction minus this one's, in
    points. A policy without language has nothing to test."""
    trained, own = ctx.state["train"], ctx.state["eval"]
    env = tabletop_env(ctx)
    tasks = env.task_names()
    if not trained["language"] or len(tasks) < 2:
        return {"skipped": "the distilled policy is not language-conditioned"}
    env = replace(env, instruction_shift=1)
    flags = [
        *env_flags("juicer_tabletop", env, ctx.sizes.video_size),
        f"--env.instruction_shift={env.instruction_shift}",
    ]
    n = ctx.sizes.eval_episodes
    info = lerobot_eval(
        ctx, "eval_other_instruction", trained["checkpoint"], flags, n, min(n, ctx.sizes.eval_batch_size)
    )
    per_task = per_task_results(ctx, "eval_other_instruction", info, tasks)
    for task, result in per_task.items():
        result["described_as"] = env.described_as(task)
    return {"per_task": per_task, "score": language_following_score(own["per_task"], per_task)}


def language_following_score(right: dict[str, dict], other: dict[str, dict]) -> float:
    """Mean over tasks of success with the right instruction minus success with another's, in points."""
    rates = [
        100 * (right[t]["successes"] / right[t]["episodes"] - other[t]["successes"] / other[t]["episodes"])
        for t in other
    ]
    return sum(rates) / len(rates)


def stage_report(ctx: Context) -> dict:
    from lerobot_juicer.pipeline.scalingup_report import write_report

    path = write_report(
        ctx.out, ctx.state, ctx.cfg, ctx.sizes, instructions_of(tabletop_env(ctx).task_names())
    )
    return {"report": str(path)}


def _summary(state: dict) -> str:
    explore = state["explore"]
    collected = sum(t["kept"] for t in explore["per_task"].values()) / max(explore["attempts"], 1)
    return (
        f"data-collection policy {100 * collected:.0f}% over {explore['attempts']} attempts, distilled policy "
        f"{100 * state['eval']['success']:.0f}% over {len(state['eval']['per_task']) * state['eval']['episodes']} "
        f"episodes; report at {state['report']['report']}"
    )


SCALINGUP = Recipe(
    name="scalingup",
    description="ScalingUp: juicer-explore, then one language-conditioned juicer_dp per tabletop domain",
    stages=[
        ("explore", stage_explore),
        ("train", stage_train),
        ("eval", stage_eval),
        ("language", stage_language),
        ("report", stage_report),
    ],
    presets=PRESETS,
    default_task="drawer",
    check_task=check_tabletop_task,
    flags=(
        "explore_episodes",
        "train_steps",
        "eval_episodes",
        "episode_seconds",
        "llm",
        "sampling",
        "text_encoder",
    ),
    env_flags=(),
    default_output_dir="outputs/scalingup/{task}",
    summary=_summary,
    task_sizes=TASK_SIZES,
)
