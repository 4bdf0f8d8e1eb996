"""The pipeline's report: one Markdown page with PNG plots and a few rollout videos, for people who
would rather look than read logs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path


def _plot_success(state: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = [("after demos + augmentation", "eval_1"), ("after collect-and-infer", "eval_2")]
    values = [100 * state[key]["success"] for _, key in stages if key in state]
    labels = [label for label, key in stages if key in state]
    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    bars = ax.bar(labels, values, color=["#4C72B0", "#55A868"][: len(values)])
    ax.bar_label(bars, fmt="%.0f%%")
    ax.set_ylim(0, 105)
    ax.set_ylabel("evaluation success (%)")
    ax.set_title("juicer_dp success per stage")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot_composition(state: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sources = [("demos", "demonstrations"), ("augment", "augmented"), ("harvest", "harvested rollouts")]
    rounds = {"round 1": ["demos", "augment"], "round 2": ["demos", "augment", "harvest"]}
    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=120)
    bottom = [0, 0]
    for key, label in sources:
        counts = [state.get(key, {}).get("episodes", 0) if key in parts else 0 for parts in rounds.values()]
        ax.bar(list(rounds), counts, bottom=bottom, label=label)
        bottom = [b + c for b, c in zip(bottom, counts, strict=True)]
    ax.set_ylabel("episodes")
    ax.set_title("training data composition")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_report(out: Path, state: dict, config: dict, sizes: dict) -> Path:
    report_dir = Path(out) / "report"
    report_dir.mkdir(exist_ok=True)
    _plot_success(state, report_dir / "success.png")
    _plot_composition(state, report_dir / "composition.png")
    videos = []
    for i, video in enumerate(state.get("eval_2", {}).get("videos", [])):
        dst = report_dir / f"rollout_{i}.mp4"
        shutil.copy2(video, dst)
        videos.append(dst.name)

    def get(stage, key, fmt="{}"):
        value = state.get(stage, {}).get(key)
        return "–" if value is None else fmt.format(value)

    lines = [
        f"# JUICER pipeline: {config['task']} on {config['robot']} ({config['preset']} preset)",
        "",
        "| stage | result | seconds |",
        "|---|---|---|",
        f"| demonstrations | {get('demos', 'episodes')} episodes, expert success "
        f"{get('demos', 'success_rate', '{:.0%}')} | {get('demos', 'stage_seconds')} |",
        f"| bottleneck annotation | {get('annotate', 'bottlenecks')} bottlenecks | {get('annotate', 'stage_seconds')} |",
        f"| augmentation | {get('augment', 'episodes')} episodes, acceptance {get('augment', 'acceptance', '{:.0%}')}"
        f" | {get('augment', 'stage_seconds')} |",
        f"| train (round 1) | {get('train_1', 'episodes')} episodes, {get('train_1', 'steps')} steps |"
        f" {get('train_1', 'stage_seconds')} |",
        f"| evaluate (round 1) | **{get('eval_1', 'success', '{:.0%}')}** of {get('eval_1', 'episodes')} |"
        f" {get('eval_1', 'stage_seconds')} |",
        f"| harvest | kept {get('harvest', 'episodes')} of {get('harvest', 'rollouts')} rollouts |"
        f" {get('harvest', 'stage_seconds')} |",
        f"| train (round 2) | {get('train_2', 'episodes')} episodes, {get('train_2', 'steps')} steps |"
        f" {get('train_2', 'stage_seconds')} |",
        f"| evaluate (round 2) | **{get('eval_2', 'success', '{:.0%}')}** of {get('eval_2', 'episodes')} |"
        f" {get('eval_2', 'stage_seconds')} |",
        "",
        "![success per stage](success.png) ![data composition](composition.png)",
        "",
    ]
    if videos:
        lines += ["Rollouts of the final policy:", ""] + [f"- [{v}]({v})" for v in videos] + [""]
    lines += [
        "## Settings",
        "",
        "```json",
        json.dumps({"config": config, "sizes": sizes}, indent=2, default=str),
        "```",
        "",
    ]
    path = report_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
