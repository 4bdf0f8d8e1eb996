"""The scalingup recipe's report: per task, the success of the policy that collected the data (juicer-explore's
kept / attempted episodes) beside the distilled policy's (lerobot-eval's episodes), a bar plot of both,
a contact sheet of the explored data and one rollout video per task.

Every figure comes from the stage results in `pipeline_state.json`: the explore counts from the dataset's
`meta/juicer_explore_attempts.json`, the evaluation's from lerobot-eval's `eval_info.json`.
"""

from __future__ import annotations

from pathlib import Path

from lerobot_juicer.pipeline.report import per_task_video_lines, rate, settings_lines


def task_rows(state: dict) -> list[dict]:
    """One row per evaluated task: its collection and distilled success counts."""
    explore, evaluated = state["explore"]["per_task"], state["eval"]["per_task"]
    other = state.get("language", {}).get("per_task", {})
    return [
        {
            "task": task,
            "collected": explore.get(task, {}).get("kept", 0),
            "attempts": explore.get(task, {}).get("attempts", 0),
            "successes": result["successes"],
            "episodes": result["episodes"],
            **(
                {
                    "described_as": other[task]["described_as"],
                    "other_successes": other[task]["successes"],
                    "other_episodes": other[task]["episodes"],
                }
                if task in other
                else {}
            ),
        }
        for task, result in evaluated.items()
    ]


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    x = np.arange(len(rows))
    collect = [100 * r["collected"] / max(r["attempts"], 1) for r in rows]
    distil = [100 * r["successes"] / max(r["episodes"], 1) for r in rows]
    fig, ax = plt.subplots(figsize=(max(5, 0.8 * len(rows) + 2), 3.6), dpi=120)
    series = [
        ("data-collection policy (explore)", collect, "#4C72B0"),
        ("distilled juicer_dp", distil, "#55A868"),
    ]
    if rows and "other_episodes" in rows[0]:
        other = [100 * r["other_successes"] / max(r["other_episodes"], 1) for r in rows]
        series.append(("distilled, told the next task's instruction", other, "#C44E52"))
    width = 0.8 / len(series)
    for i, (label, values, color) in enumerate(series):
        ax.bar(x + (i - (len(series) - 1) / 2) * width, values, width, label=label, color=color)
    ax.set_xticks(x, [r["task"].replace("_", "\n", 1) for r in rows], fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    ax.set_title("success per task")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_report(out: Path, state: dict, cfg, sizes, instructions: dict[str, str]) -> Path:
    """Write `<out>/report/report.md`; `instructions` maps each task to its instruction."""
    from lerobot_juicer.datagen.annotation.flags import load_dataset
    from lerobot_juicer.datagen.dataset.pictures import save_contact_sheet

    report_dir = Path(out) / "report"
    report_dir.mkdir(exist_ok=True)
    rows = task_rows(state)
    _plot(rows, report_dir / "success.png")
    explore, train, evaluation = state["explore"], state["train"], state["eval"]
    language = state.get("language", {})
    shifted = "score" in language
    lines = [
        f"# ScalingUp distillation: {cfg.env.task} on {cfg.env.robot} ({cfg.preset} preset)",
        "",
        f"Data collection: juicer-explore, planner `{explore['planner']}` with verify & retry, "
        f"{explore['episodes']} episodes kept of {explore['attempts']} attempts "
        f"({explore['frames']} frames, {explore['stage_seconds']} s). Distillation: one `juicer_dp` "
        f"({'language-conditioned on ' + str(len(train['instructions'])) + ' instructions' if train['language'] else 'without language: one instruction'}), "
        f"{train['steps']} lerobot-train steps on {train['episodes']} episodes ({train['stage_seconds']} s). "
        f"Evaluation: lerobot-eval, {evaluation['episodes']} episodes per task ({evaluation['stage_seconds']} s).",
        "",
        "| task | instruction | data-collection policy: success (kept / attempts) | distilled policy: success "
        "(successes / episodes) |" + (" distilled, told the next task's instruction |" if shifted else ""),
        "|---|---|---|---|" + ("---|" if shifted else ""),
    ]
    for r in rows:
        lines.append(
            f"| {r['task']} | {instructions.get(r['task'], '?')} | {rate(r['collected'], r['attempts'])} | "
            f"**{rate(r['successes'], r['episodes'])}** |"
            + (
                f" {rate(r['other_successes'], r['other_episodes'])} ({r['described_as']}) |"
                if shifted
                else ""
            )
        )
    keys = ("collected", "attempts", "successes", "episodes") + (
        ("other_successes", "other_episodes") if shifted else ()
    )
    total = {k: sum(r[k] for r in rows) for k in keys}
    lines += [
        f"| **all** | | {rate(total['collected'], total['attempts'])} | "
        f"**{rate(total['successes'], total['episodes'])}** |"
        + (f" {rate(total['other_successes'], total['other_episodes'])} |" if shifted else ""),
        "",
    ]
    if shifted:
        lines += [
            f"**Language following: {language['score']:+.1f} points** (mean over tasks of the success with the "
            "task's own instruction minus the success when lerobot-eval describes it by the next task's, "
            "`--env.instruction_shift=1`; the success check stays the task's own, so a policy that follows "
            "its instruction scores high, one that ignores it about 0)."
            + (
                " The distilled policy succeeded in no episode with the right instruction, so this score says "
                "nothing about language yet."
                if total["successes"] == 0
                else ""
            ),
            "",
        ]
    elif language.get("skipped"):
        lines += [f"Language following: not measured ({language['skipped']}).", ""]
    lines += ["![success per task](success.png)", ""]
    root = Path(out) / "datasets" / "explore"
    if (root / "meta" / "info.json").exists():
        save_contact_sheet(load_dataset("local/explore", root), report_dir / "explore.png")
        lines += ["An explored episode (episode 0):", "", "![explore](explore.png)", ""]
    lines += per_task_video_lines(
        evaluation["per_task"], report_dir, "Rollouts of the distilled policy (lerobot-eval):"
    )
    lines += settings_lines(cfg, sizes)
    path = report_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
