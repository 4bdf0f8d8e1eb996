"""`juicer-pipeline --recipe=multitask`: one language-conditioned `juicer_dp` for several assembly tasks,
against one single-task policy per task at equal total training steps.

    juicer-pipeline --recipe=multitask --env.task=one_leg,round_table,lamp --preset=quick

Per task, JUICER's data stages (scripted demonstrations → bottleneck annotation → augmentation), each in
`<output_dir>/tasks/<task>/` with its own state file, so a killed run loses at most one task's stage in
flight → lerobot-train of one `juicer_dp` on every task's data, conditioned on each episode's instruction →
lerobot-eval on the task list (LeRobot's multi-task env contract: one vector env per task, success per
task) → per task, a policy trained on that task's data alone for `train_steps / number of tasks` steps,
evaluated on the same episodes → a report that sets the two side by side.

Observations are the joints and both cameras: the tasks' part poses (`environment_state`) differ in size,
and a policy that tells tasks apart by its instruction, not by the shape of its input, is the point.
Collect-and-infer is the juicer recipe's; this one asks what sharing one network across tasks costs or buys.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from types import SimpleNamespace

from lerobot_juicer.pipeline import loop
from lerobot_juicer.pipeline.loop import (
    STATE_FILE,
    TASK_SIZES,
    Context,
    env_flags,
    lerobot_eval,
    lerobot_train,
    per_task_results,
    run_stage,
    training_set,
)
from lerobot_juicer.pipeline.recipes import Recipe, check_text_encoder, env_of_world, load_presets


@dataclass(frozen=True)
class MultitaskPreset:
    """Sizes of every stage; `quick` is the juicer recipe's camera sizes (hours on a 2-core CPU: a camera
    policy's training step costs seconds there, see the README), `paper` is JUICER's scale for GPU users."""

    demos: int  # per task
    augment: int  # per task
    # The multi-task policy's steps; each single-task policy gets `train_steps // number of tasks`.
    train_steps: int
    eval_episodes: int  # per task, for both arms
    batch_size: int
    obs_type: str
    image_size: int
    device: str
    policy_args: tuple[str, ...]
    # juicer_dp's CLIP text tower (`--text_encoder` overrides it).
    text_encoder: str
    num_workers: int = 2  # lerobot-train's data-loader processes
    # Evaluation episodes' length in seconds, both arms; None: each task's own. The data stages always
    # take each task's own (the `paper` preset's JUICER horizons).
    episode_seconds: float | None = None


PRESETS: dict[str, MultitaskPreset] = load_presets(
    MultitaskPreset, Path(__file__).with_name("multitask_presets.json")
)
# The furniture's `paper` data sizes are JUICER's, as in the juicer recipe (collect-and-infer's aside).
MULTITASK_TASK_SIZES = {
    preset: {
        task: {k: v for k, v in sizes.items() if k in MultitaskPreset.__dataclass_fields__}
        for task, sizes in tasks.items()
    }
    for preset, tasks in TASK_SIZES.items()
}


def check_task_list(task: str, robot: str) -> None:
    """Two or more assembly tasks; one is pointed to the juicer recipe, a tabletop name to scalingup."""
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig, JuicerTabletopEnvConfig

    hint = (
        "a tabletop task, which --recipe=multitask does not run: pass --recipe=scalingup for it, "
        "or a list of assembly tasks (one_leg,round_table,lamp)"
    )
    env = env_of_world(task, robot, JuicerAssemblyEnvConfig, JuicerTabletopEnvConfig, hint)
    tasks = env.task_names()
    if len(tasks) < 2:
        raise ValueError(
            f"--recipe=multitask trains one policy for several tasks, got only {task}: pass a comma-separated "
            "list (--env.task=one_leg,lamp), or --recipe=juicer for one task"
        )
    if len(set(tasks)) < len(tasks):
        raise ValueError(f"--env.task={task} names a task twice")


# ---------------------------------------------------------------- helpers
def tasks_of(ctx: Context) -> list[str]:
    return ctx.env_config().task_names()


def task_context(ctx: Context, task: str) -> Context:
    """The juicer recipe's context for one task of the list: its folder `<out>/tasks/<task>`, its sizes
    (the task's own episode length, `--episode_seconds` being evaluation's) and its saved state. Juicer's
    data stages read only `cfg.env` and `cfg.seed` of it."""
    cfg = SimpleNamespace(env=replace(ctx.cfg.env, task=task), seed=ctx.cfg.seed)
    own = MULTITASK_TASK_SIZES.get(ctx.cfg.preset, {}).get(task, {})
    sizes = replace(ctx.cfg.sizes(task), episode_seconds=own.get("episode_seconds"))
    out = ctx.path("tasks", task)
    out.mkdir(parents=True, exist_ok=True)
    state_path = out / STATE_FILE
    state = json.loads(state_path.read_text()) if state_path.exists() else {}
    return Context(cfg, sizes, out, state)


def run_once(sub: Context, name: str, stage) -> dict:
    """`stage(sub)` recorded as `name` in the task's state, unless it completed before."""
    return run_stage(sub, name, stage, label=f"{sub.cfg.env.task}: {name}")


def _task_data(sub: Context) -> list[Path]:
    """The task's generated datasets that hold episodes, in the loop's order."""
    roots = [sub.path("datasets", name) for name in ("demos", "augmented")]
    return [r for r in roots if (r / "meta" / "info.json").exists()]


def eval_env(ctx: Context, task: str | None = None):
    """The evaluation env of the list (or of one `task`): the parent's episode length for both arms."""
    env = ctx.env_config()
    return env if task is None else replace(env, task=task)


# ---------------------------------------------------------------- stages
def stage_data(ctx: Context) -> dict:
    check_text_encoder(ctx.sizes.text_encoder)  # before the demonstrations' minutes, not at training
    per_task = {}
    for task in tasks_of(ctx):
        sub = task_context(ctx, task)
        per_task[task] = {
            "demos": run_once(sub, "demos", loop.stage_demos),
            "annotate": run_once(sub, "annotate", loop.stage_annotate),
            "augment": run_once(sub, "augment", loop.stage_augment),
        }
    empty = [t for t, r in per_task.items() if not r["demos"]["episodes"]]
    if empty:
        raise RuntimeError(f"the expert recorded no demonstration of {', '.join(empty)}: nothing to train on")
    return {"per_task": per_task}


def stage_train(ctx: Context) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from lerobot_juicer.policies.juicer_dp.language_juicer_dp import dataset_instructions

    repo_id, root = "local/train", ctx.path("datasets", "train")
    sources = [r for task in tasks_of(ctx) for r in _task_data(task_context(ctx, task))]
    training_set(repo_id, root, sources)
    instructions = dataset_instructions(LeRobotDatasetMetadata(repo_id, root=root))
    policy = [
        "--policy.type=juicer_dp",
        *ctx.sizes.policy_args,
        "--policy.use_language=true",
        f"--policy.text_encoder={ctx.sizes.text_encoder}",
    ]
    result = lerobot_train(ctx, "train", repo_id, root, ctx.sizes.train_steps, policy)
    return {**result, "instructions": instructions}


def stage_eval(ctx: Context) -> dict:
    n = ctx.sizes.eval_episodes
    info = lerobot_eval(
        ctx,
        "eval",
        ctx.state["train"]["checkpoint"],
        env_flags("juicer_assembly", eval_env(ctx)),
        n,
        min(n, 5),
    )
    return {"episodes": n, "per_task": per_task_results(ctx, "eval", info, tasks_of(ctx))}


def _train_single(sub: Context, steps: int, policy: list[str]) -> dict:
    repo_id, root = "local/single", sub.path("datasets", "single")
    training_set(repo_id, root, _task_data(sub))
    return lerobot_train(sub, "single_train", repo_id, root, steps, policy)


def _evaluate_single(sub: Context, env, episodes: int) -> dict:
    checkpoint = sub.state["single_train"]["checkpoint"]
    flags = env_flags("juicer_assembly", env)
    info = lerobot_eval(sub, "single_eval", checkpoint, flags, episodes, min(episodes, 5))
    return {"episodes": episodes, **per_task_results(sub, "single_eval", info, [env.task])[env.task]}


def stage_single(ctx: Context) -> dict:
    """Per task, a policy of the same architecture without language on that task's data alone, for the
    multi-task policy's steps divided by the number of tasks, evaluated on the same episodes (lerobot-eval
    seeds each task's env alike in both)."""
    tasks = tasks_of(ctx)
    steps = max(1, ctx.sizes.train_steps // len(tasks))
    policy = ["--policy.type=juicer_dp", *ctx.sizes.policy_args, "--policy.use_language=false"]
    per_task = {}
    for task in tasks:
        sub = task_context(ctx, task)
        trained = run_once(sub, "single_train", partial(_train_single, steps=steps, policy=policy))
        env = eval_env(ctx, task)
        evaluated = run_once(
            sub, "single_eval", partial(_evaluate_single, env=env, episodes=ctx.sizes.eval_episodes)
        )
        per_task[task] = {"train": trained, "eval": evaluated}
    return {"steps_per_task": steps, "per_task": per_task}


def stage_report(ctx: Context) -> dict:
    from lerobot_juicer.pipeline.multitask_report import write_report

    return {"report": str(write_report(ctx.out, ctx.state, ctx.cfg, ctx.sizes))}


def _summary(state: dict) -> str:
    multi, single = state["eval"]["per_task"], state["single"]["per_task"]
    episodes = sum(r["episodes"] for r in multi.values())
    return (
        f"multi-task policy {sum(r['successes'] for r in multi.values())}/{episodes}, single-task policies "
        f"{sum(r['eval']['successes'] for r in single.values())}/{episodes} at equal total steps; "
        f"report at {state['report']['report']}"
    )


MULTITASK = Recipe(
    name="multitask",
    description="one language-conditioned juicer_dp for several assembly tasks, against single-task policies",
    stages=[
        ("data", stage_data),
        ("train", stage_train),
        ("eval", stage_eval),
        ("single", stage_single),
        ("report", stage_report),
    ],
    presets=PRESETS,
    task_sizes=MULTITASK_TASK_SIZES,
    default_task="one_leg,round_table,lamp",
    check_task=check_task_list,
    flags=("demos", "augment", "train_steps", "eval_episodes", "episode_seconds", "text_encoder"),
    env_flags=("screw",),
    default_output_dir="outputs/multitask/{task}",
    summary=_summary,
)
