"""The pipeline's report: one Markdown page with PNG plots, a contact sheet of each generated dataset
and a few rollout videos, for people who would rather look than read logs.

Contact sheets come from `DatasetPictures`: the quick pipeline's datasets are state-only, so their
frames are rendered from `sim_state`. The rollout videos are lerobot-eval's, drawn by the env's
`render()` at its visualization size (the pipeline asks for `VIDEO_SIZE`), not at the observations'.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

VIDEO_SIZE = 224  # px, side of the rollout videos lerobot-eval writes for the report
# Datasets shown as contact sheets, in the order of the loop, with what one episode of each is.
SHEETS = [("demos", "a demonstration"), ("augmented", "an augmented episode"), ("rollouts", "a kept rollout")]


def rate(k: int, n: int) -> str:
    """`k` successes of `n` as a percentage with its counts."""
    return f"{100 * k / n:.0f} % ({k} / {n})" if n else "– (0 / 0)"


def per_task_video_lines(per_task: dict[str, dict], report_dir: Path, heading: str) -> list[str]:
    """Copy each task's evaluation videos (`per_task[task]["videos"]`) into `report_dir`; Markdown lines
    under `heading` listing them, none when there are none."""
    videos = []
    for task, result in per_task.items():
        for i, video in enumerate(result.get("videos", [])):
            dst = report_dir / f"rollout_{task}_{i}.mp4"
            shutil.copy2(video, dst)
            videos.append(f"- {task}: [{dst.name}]({dst.name})")
    return [heading, "", *videos, ""] if videos else []


def settings_lines(cfg, sizes) -> list[str]:
    """The report's settings section: the pipeline config (an LLM API key redacted) and its sizes."""
    from dataclasses import asdict

    settings = {"config": json.loads(json.dumps(asdict(cfg), default=str)), "sizes": asdict(sizes)}
    if (settings["config"].get("llm") or {}).get("api_key"):
        settings["config"]["llm"]["api_key"] = "<redacted>"
    return ["## Settings", "", "```json", json.dumps(settings, indent=2, default=str), "```", ""]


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


def _contact_sheets(datasets: dict[str, tuple[str, Path]], report_dir: Path) -> list[str]:
    """A contact sheet of the first episode of each dataset that exists; Markdown lines showing them."""
    from lerobot_juicer.datagen.annotation.flags import load_dataset
    from lerobot_juicer.datagen.dataset.pictures import save_contact_sheet

    lines = []
    for name, what in SHEETS:
        if name not in datasets or not (Path(datasets[name][1]) / "meta" / "info.json").exists():
            continue
        dataset = load_dataset(*datasets[name])
        if dataset.num_episodes == 0:
            continue
        save_contact_sheet(dataset, report_dir / f"{name}.png")
        origin = "rendered from sim_state" if not dataset.meta.camera_keys else "recorded cameras"
        lines += [f"{what.capitalize()} ({name}, episode 0; {origin}):", "", f"![{name}]({name}.png)", ""]
    return lines


def _video_size(path: Path) -> str:
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        return f"{stream.codec_context.width}×{stream.codec_context.height} px"


def write_report(
    out: Path, state: dict, config: dict, sizes: dict, datasets: dict[str, tuple[str, Path]] | None = None
) -> Path:
    """Write `<out>/report/report.md`; `datasets` maps a stage's dataset name to (repo_id, root)."""
    report_dir = Path(out) / "report"
    report_dir.mkdir(exist_ok=True)
    _plot_success(state, report_dir / "success.png")
    _plot_composition(state, report_dir / "composition.png")
    sheets = _contact_sheets(datasets or {}, report_dir)
    videos = []
    for i, video in enumerate(state.get("eval_2", {}).get("videos", [])):
        dst = report_dir / f"rollout_{i}.mp4"
        shutil.copy2(video, dst)
        videos.append(dst.name)

    env = config["env"]

    def get(stage, key, fmt="{}"):
        value = state.get(stage, {}).get(key)
        return "–" if value is None else fmt.format(value)

    lines = [
        f"# JUICER pipeline: {env['task']}{' (screwed)' if env.get('screw') else ''} on {env['robot']} "
        f"({config['preset']} preset)",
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
    lines += sheets
    if videos:
        size = _video_size(report_dir / videos[0])
        lines += [f"Rollouts of the final policy (lerobot-eval, {size}):", ""]
        lines += [f"- [{v}]({v})" for v in videos] + [""]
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
