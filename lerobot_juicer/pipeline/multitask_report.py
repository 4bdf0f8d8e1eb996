"""The multitask recipe's report: per task, its data (demonstrations, augmentation) and the success of the
one language-conditioned policy beside that of the task's own policy trained at the same share of steps,
a bar plot of both, a contact sheet of each task's first demonstration and one rollout video per task.

Every figure comes from the stage results in `pipeline_state.json` (lerobot-eval's `eval_info.json` for
the successes).
"""

from __future__ import annotations

from pathlib import Path

from lerobot_juicer.pipeline.report import per_task_video_lines, rate, settings_lines


def task_rows(state: dict) -> list[dict]:
    """One row per task: its data counts and both policies' success counts."""
    data, multi, single = state["data"]["per_task"], state["eval"]["per_task"], state["single"]["per_task"]
    return [
        {
            "task": task,
            "demos": data[task]["demos"]["episodes"],
            "expert_success": data[task]["demos"]["success_rate"],
            "augmented": data[task]["augment"]["episodes"],
            "multi": (multi[task]["successes"], multi[task]["episodes"]),
            "single": (single[task]["eval"]["successes"], single[task]["eval"]["episodes"]),
        }
        for task in data
    ]


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(5, 1.1 * len(rows) + 2), 3.6), dpi=120)
    for offset, key, label, colour in (
        (-0.2, "multi", "one multi-task juicer_dp", "#4C72B0"),
        (0.2, "single", "one juicer_dp per task", "#DD8452"),
    ):
        values = [100 * r[key][0] / max(r[key][1], 1) for r in rows]
        bars = ax.bar(x + offset, values, 0.4, label=label, color=colour)
        ax.bar_label(bars, fmt="%.0f%%", fontsize=7)
    ax.set_xticks(x, [r["task"] for r in rows], fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("evaluation success (%)")
    ax.set_title("success per task at equal total training steps")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_report(out: Path, state: dict, cfg, sizes) -> Path:
    """Write `<out>/report/report.md`."""
    from lerobot_juicer.datagen.annotation.flags import load_dataset
    from lerobot_juicer.datagen.dataset.pictures import save_contact_sheet

    out = Path(out)
    report_dir = out / "report"
    report_dir.mkdir(exist_ok=True)
    rows = task_rows(state)
    _plot(rows, report_dir / "success.png")
    train, single = state["train"], state["single"]
    screw = " (screwed)" if cfg.env.screw else ""
    lines = [
        f"# JUICER multi-task: {cfg.env.task}{screw} on {cfg.env.robot} ({cfg.preset} preset)",
        "",
        f"One `juicer_dp` conditioned on {len(train['instructions'])} instructions, {train['steps']} "
        f"lerobot-train steps on {train['episodes']} episodes of every task ({train['stage_seconds']} s), "
        f"against one `juicer_dp` per task without language, {single['steps_per_task']} steps each on that "
        f"task's episodes. Evaluation: lerobot-eval, {state['eval']['episodes']} episodes per task, the same "
        "seeds for both.",
        "",
        "| task | demonstrations (expert success) | augmented | multi-task policy | single-task policy |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['task']} | {r['demos']} ({r['expert_success']:.0%}) | {r['augmented']} | "
            f"**{rate(*r['multi'])}** | **{rate(*r['single'])}** |"
        )
    totals = {k: [sum(r[k][i] for r in rows) for i in (0, 1)] for k in ("multi", "single")}
    lines += [
        f"| **all** | {sum(r['demos'] for r in rows)} | {sum(r['augmented'] for r in rows)} | "
        f"**{rate(*totals['multi'])}** | **{rate(*totals['single'])}** |",
        "",
        "![success per task](success.png)",
        "",
    ]
    for r in rows:
        root = out / "tasks" / r["task"] / "datasets" / "demos"
        if (root / "meta" / "info.json").exists():
            save_contact_sheet(load_dataset("local/demos", root), report_dir / f"demos_{r['task']}.png")
            lines += [f"A demonstration of {r['task']}:", "", f"![{r['task']}](demos_{r['task']}.png)", ""]
    lines += per_task_video_lines(
        state["eval"]["per_task"], report_dir, "Rollouts of the multi-task policy (lerobot-eval):"
    )
    lines += settings_lines(cfg, sizes)
    path = report_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
