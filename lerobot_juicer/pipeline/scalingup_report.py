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
    return [
        {
            "task": task,
            "collected": explore.get(task, {}).get("kept", 0),
            "attempts": explore.get(task, {}).get("attempts", 0),
            "successes": result["successes"],
            "episodes": result["episodes"],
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
    ax.bar(x - 0.2, collect, 0.4, label="data-collection policy (explore)", color="#4C72B0")
    ax.bar(x + 0.2, distil, 0.4, label="distilled juicer_dp (lerobot-eval)", color="#55A868")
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
        "(successes / episodes) |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['task']} | {instructions.get(r['task'], '?')} | {rate(r['collected'], r['attempts'])} | "
            f"**{rate(r['successes'], r['episodes'])}** |"
        )
    total = {k: sum(r[k] for r in rows) for k in ("collected", "attempts", "successes", "episodes")}
    lines += [
        f"| **all** | | {rate(total['collected'], total['attempts'])} | "
        f"**{rate(total['successes'], total['episodes'])}** |",
        "",
        "![success per task](success.png)",
        "",
    ]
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
