"""ScalingUp's Table 2 at CPU scale: per tabletop domain, the data-collection policy (juicer-explore's
oracle planner with verify & retry) against the language-conditioned `juicer_dp` distilled from its
data, measured one (domain, robot, seed) cell at a time.

    python benchmarks/distillation.py --domains balance transport --seeds 0
    python benchmarks/distillation.py --domains catapult --text_encoder openai/clip-vit-base-patch32
    python benchmarks/distillation.py --domains balance --sampling canonical
    python benchmarks/distillation.py --report

Each cell is a `juicer-pipeline --recipe=scalingup` run (explore → train → evaluate per task → language
following → report) at the quick preset with the cell's sizes. The data-collection policy's success is
the share of juicer-explore's attempts it kept; the distilled policy's is lerobot-eval's over
`--eval_episodes` per task; the language-following score (multi-task domains) is the mean over tasks of
the success with the task's own instruction minus that with the next task's, in points.

A finished cell is written at once, atomically, to
`<results_dir>/<domain>_<robot>_e<explore episodes>_t<training steps>[_<sampling>]_s<seed>.json` (the
sampling style named where it is not the default)
(`--commit` also commits it); a rerun skips cells whose file holds the same settings and refuses, naming
the field, one whose settings differ; a cell stopped midway resumes from its pipeline folder under
`--output_dir`. `--report` reads the files alone and writes `table.md` and `table.png` next to them.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import shlex
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if not __package__:  # run as `python benchmarks/distillation.py`: its folder's siblings by package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.result_files import (
    REPO,
    GitError,
    add_driver_arguments,
    add_sampling_argument,
    check_poolable,
    commit_file,
    is_done,
    module_digest,
    pct,
    read_record,
    report_only,
    run_provenance,
    settings_digest,
    wilson_interval,
    write_atomic,
    write_tables,
)
from lerobot_juicer.explore.sampling import DEFAULT_SAMPLING

if TYPE_CHECKING:
    from lerobot_juicer.pipeline.loop import PipelineConfig

RESULTS_DIR = REPO / "benchmarks" / "results" / "distillation"
KIND = "distillation"
# Execution details that do not change what a cell measures, left out of its settings.
NOT_SETTINGS = ("num_workers", "explore_workers", "video_size")
# ScalingUp's Table 2 (200 trials per domain): its data-collection policy (6-DoF utilities with verify &
# retry) and its distilled policy, in %.
PAPER = {
    "balance": (45.0, 79.0),
    "catapult": (7.3, 58.3),
    "transport": (82.0, 80.0),
    "mailbox": (3.0, 62.0),
    "drawer": (31.8, 55.8),
}
REQUIRED = {
    "settings": ("domain", "tasks", "task_versions", "robot", "seed", "planner", "eval_episodes"),
    "result": ("collection", "distilled", "language"),
    "provenance": ("git_commit", "command"),
}


# ---- cell settings and result files -------------------------------------------------------------


@functools.cache  # the same folder for every cell of a run: its weights are read once
def text_encoder_identity(name_or_path: str) -> str:
    """A Hub id as it is; a local folder by its name and a digest of its weights and config, so that a
    result file names no local path and two different local encoders never read as the same."""
    path = Path(name_or_path).expanduser()
    if not path.is_dir():
        return name_or_path
    digest = hashlib.sha256()
    for file in sorted(p for p in path.iterdir() if p.suffix in (".json", ".safetensors", ".bin")):
        with file.open("rb") as f:
            while chunk := f.read(1 << 22):
                digest.update(chunk)
    return f"local folder {path.name} (sha256 {digest.hexdigest()[:12]})"


@dataclass
class Cell:
    pipeline: PipelineConfig  # its output_dir is set when the cell runs
    settings: dict
    text_encoder_arg: str | None  # as given on the command line (a local path is not recorded)

    @property
    def name(self) -> str:
        s = self.settings
        sizes = f"e{s['explore_episodes']}_t{s['train_steps']}"
        if s["sampling"] != DEFAULT_SAMPLING:
            sizes += f"_{s['sampling']}"
        return f"{s['domain'].replace(',', '+')}_{s['robot']}_{sizes}_s{s['seed']}"


def make_cell(
    domain: str,
    robot: str,
    seed: int,
    explore_episodes: int,
    train_steps: int,
    eval_episodes: int,
    episode_seconds: float | None = None,
    text_encoder: str | None = None,
    sampling: str = DEFAULT_SAMPLING,
) -> Cell:
    """The pipeline config of one cell and its settings: everything its successes depend on."""
    from lerobot_juicer.envs.tasks import get_task_class
    from lerobot_juicer.envs.tasks.tabletop.base import domain_tasks
    from lerobot_juicer.explore import oracle
    from lerobot_juicer.pipeline.loop import PipelineConfig, PipelineEnvConfig

    cfg = PipelineConfig(
        recipe="scalingup",
        env=PipelineEnvConfig(task=domain, robot=robot),
        seed=seed,
        explore_episodes=explore_episodes,
        train_steps=train_steps,
        eval_episodes=eval_episodes,
        episode_seconds=episode_seconds,
        text_encoder=text_encoder,
        sampling=sampling,
    )  # refuses an unknown domain, a task list spanning domains, or a bad size, with its message
    tasks = domain_tasks(domain)
    sizes = {k: v for k, v in asdict(cfg.sizes()).items() if k not in NOT_SETTINGS}
    # One task trains without language (the recipe's rule): its text encoder is not part of the cell.
    sizes["text_encoder"] = text_encoder_identity(sizes["text_encoder"]) if len(tasks) > 1 else None
    settings = {
        "domain": domain,
        "tasks": tasks,
        "task_versions": {t: module_digest(get_task_class(t)) for t in tasks},
        "robot": robot,
        "seed": seed,
        "planner": "oracle",
        "planner_version": module_digest(oracle.tasks_with_plans),
        "sampling": sampling,
        "preset": cfg.preset,
        **sizes,
    }
    return Cell(cfg, json.loads(json.dumps(settings)), text_encoder)


def read_result(path: Path) -> dict:
    return read_record(path, REQUIRED, KIND)


def counts(per_task: dict[str, dict], k: str, n: str) -> dict:
    """Totals of two counts over tasks, and the counts per task."""
    return {
        k: sum(r[k] for r in per_task.values()),
        n: sum(r[n] for r in per_task.values()),
        "per_task": {t: {k: r[k], n: r[n]} for t, r in per_task.items()},
    }


def cell_result(state: dict) -> dict:
    """What a finished scalingup pipeline state says about the cell."""
    explore, evaluated, language = state["explore"], state["eval"], state["language"]
    other = (
        {"skipped": language["skipped"]}
        if "skipped" in language
        else {
            "score": language["score"],
            **counts(language["per_task"], "successes", "episodes"),
            "described_as": {t: r["described_as"] for t, r in language["per_task"].items()},
        }
    )
    return {
        "collection": counts(explore["per_task"], "kept", "attempts"),
        "distilled": counts(evaluated["per_task"], "successes", "episodes"),
        "language": other,
        "training": {k: state["train"][k] for k in ("steps", "episodes", "frames", "language")},
        # Wall-clock, load-dependent: not a figure to report from a run beside other work.
        "stage_seconds": {k: v["stage_seconds"] for k, v in state.items() if "stage_seconds" in v},
    }


def cell_command(cell: Cell) -> str:
    """The command that reruns exactly this cell (relative to the repository, no local paths)."""
    s = cell.settings
    words = ["python", "benchmarks/distillation.py", "--domains", s["domain"], "--robot", s["robot"]]
    words += ["--seeds", str(s["seed"])]
    words += ["--explore_episodes", str(s["explore_episodes"]), "--train_steps", str(s["train_steps"])]
    words += ["--eval_episodes", str(s["eval_episodes"])]
    if s["sampling"] != DEFAULT_SAMPLING:
        words += ["--sampling", s["sampling"]]
    if cell.pipeline.episode_seconds is not None:
        words += ["--episode_seconds", str(cell.pipeline.episode_seconds)]
    command = shlex.join(words)
    if cell.text_encoder_arg and s["text_encoder"]:
        shown = cell.text_encoder_arg if s["text_encoder"] == cell.text_encoder_arg else "<that folder>"
        command += f" --text_encoder {shlex.quote(shown)}"
    return command


def run_cell(cell: Cell, results_dir: Path, output_dir: Path, commit: bool) -> dict:
    from dataclasses import replace

    from lerobot_juicer.pipeline.loop import run

    provenance = run_provenance(results_dir)
    out = output_dir / f"{cell.name}_{settings_digest(cell.settings)}"
    record = {
        "settings": cell.settings,
        "result": cell_result(run(replace(cell.pipeline, output_dir=out))),
        "provenance": {**provenance, "command": cell_command(cell)},
    }
    path = results_dir / f"{cell.name}.json"
    write_atomic(path, record)
    if commit:
        commit_file(path, f"distillation: {cell.name}: {headline(record)}")
    return record


def headline(record: dict) -> str:
    c, d = record["result"]["collection"], record["result"]["distilled"]
    return f"collection {c['kept']}/{c['attempts']}, distilled {d['successes']}/{d['episodes']}"


# ---- the table ----------------------------------------------------------------------------------


ROW_KEY = ("robot", "domain", "explore_episodes", "train_steps", "sampling")


def group_cells(records: dict[str, dict]) -> dict[tuple, list[tuple[str, dict]]]:
    """(robot, domain, explore episodes, training steps, sampling) → its cells; refuses cells of one row that
    differ in another setting than the seed, or repeat a seed."""
    rows: dict[tuple, list[tuple[str, dict]]] = {}
    for name, record in sorted(records.items()):
        rows.setdefault(tuple(record["settings"][k] for k in ROW_KEY), []).append((name, record))
    for cells in rows.values():
        check_poolable(cells, "domain")
    return dict(sorted(rows.items()))


def _pooled(cells: list[tuple[str, dict]], part: str, k: str, n: str) -> tuple[int, int]:
    return (
        sum(r["result"][part][k] for _, r in cells),
        sum(r["result"][part][n] for _, r in cells),
    )


def _rate(k: int, n: int) -> str:
    if n == 0:
        return "– (0 episodes)"
    lo, hi = wilson_interval(k, n)
    return f"{pct(k / n)} ({k}/{n}; {pct(lo)} – {pct(hi)})"


def _domain_of(tasks: list[str]) -> str:
    from lerobot_juicer.envs.tasks import get_task_class

    return get_task_class(tasks[0]).domain


def _language_text(cells: list[tuple[str, dict]]) -> str:
    scores = [r["result"]["language"]["score"] for _, r in cells if "score" in r["result"]["language"]]
    if not scores:
        return "– (one task)"
    text = f"{sum(scores) / len(scores):+.0f} points"
    if _pooled(cells, "distilled", "successes", "episodes")[0] == 0:
        text += " (no success: says nothing)"
    return text


def markdown_table(rows: dict[tuple, list[tuple[str, dict]]], n_files: int) -> str:
    lines = [
        f"Generated by `python benchmarks/distillation.py --report` from {n_files} result files.",
        "Rates pooled over seeds with 95 % Wilson intervals; collection is the share of juicer-explore's "
        "attempts (oracle planner, verify & retry) it kept, distilled is lerobot-eval's per-task episodes; "
        "the paper's columns are ScalingUp's Table 2 (200 trials).",
        "",
        "| robot | domain | tasks | seeds | explore episodes / training steps | sampling "
        "| data-collection policy | distilled policy | language following | paper: collection / distilled |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    per_task_lines: list[str] = []
    for (robot, domain, *_), cells in rows.items():
        s = cells[0][1]["settings"]
        seeds = ", ".join(str(r["settings"]["seed"]) for _, r in cells)
        paper = PAPER.get(_domain_of(s["tasks"]))
        lines.append(
            f"| {robot} | {domain} | {len(s['tasks'])} | {seeds} | {s['explore_episodes']} / {s['train_steps']} "
            f"| {s['sampling']} "
            f"| {_rate(*_pooled(cells, 'collection', 'kept', 'attempts'))} "
            f"| {_rate(*_pooled(cells, 'distilled', 'successes', 'episodes'))} | {_language_text(cells)} "
            f"| {f'{paper[0]:.1f} / {paper[1]:.1f}' if paper else '–'} |"
        )
        if len(s["tasks"]) > 1:
            sizes = f"{s['explore_episodes']} explored episodes per task, {s['train_steps']} steps"
            per_task_lines += [f"**{domain} on {robot} ({sizes}), per task**", ""]
            per_task_lines += ["| task | collection | distilled | told the next task's instruction |"]
            per_task_lines += ["|---|---|---|---|"]
            got = [r["result"] for _, r in cells]
            for task in s["tasks"]:
                c = [sum(g["collection"]["per_task"][task][x] for g in got) for x in ("kept", "attempts")]
                d = [sum(g["distilled"]["per_task"][task][x] for g in got) for x in ("successes", "episodes")]
                told = [g["language"]["per_task"][task] for g in got if "per_task" in g["language"]]
                o = [sum(t[x] for t in told) for x in ("successes", "episodes")] if told else None
                per_task_lines.append(f"| {task} | {_rate(*c)} | {_rate(*d)} | {_rate(*o) if o else '–'} |")
            per_task_lines.append("")
    commits = sorted(
        {(r["provenance"].get("git_commit") or "unknown")[:7] for c in rows.values() for _, r in c}
    )
    return "\n".join([*lines, "", f"Commits {', '.join(commits)}.", "", *per_task_lines])


def plot_table(rows: dict[tuple, list[tuple[str, dict]]], path: Path) -> None:
    """Collection vs distilled success per domain, with Wilson whiskers and the paper's as ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 + 1.4 * len(rows)), 3.6), dpi=120)
    paper = [PAPER.get(_domain_of(cells[0][1]["settings"]["tasks"])) for cells in rows.values()]
    series = (
        ("collection", "kept", "attempts", "#8172B2"),
        ("distilled", "successes", "episodes", "#55A868"),
    )
    for j, (part, k, n, colour) in enumerate(series):
        xs, ys, errs = [], [], [[], []]
        for i, cells in enumerate(rows.values()):
            got, total = _pooled(cells, part, k, n)
            if not total:
                continue
            lo, hi = wilson_interval(got, total)
            xs.append(i + (j - 0.5) * 0.38)
            ys.append(100 * got / total)
            errs[0].append(100 * (got / total - lo))
            errs[1].append(100 * (hi - got / total))
        ax.bar(xs, ys, width=0.36, color=colour, alpha=0.85, label=f"{part} (ours)")
        ax.errorbar(xs, ys, yerr=errs, fmt="none", ecolor="black", capsize=3)
        ax.plot(
            [i + (j - 0.5) * 0.38 for i, p in enumerate(paper) if p],
            [p[j] for p in paper if p],
            "_",
            color="black",
            markersize=16,
            markeredgewidth=2,
            label="ScalingUp Table 2" if j == 0 else None,
        )
    ax.set_xticks(
        range(len(rows)),
        [f"{d.replace(',', ',\n')}\n({r}, {e} / {t}, {m})" for r, d, e, t, m in rows],
        fontsize=7,
    )
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=3, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_report(results_dir: Path) -> tuple[Path, Path]:
    return write_tables(results_dir, read_result, group_cells, markdown_table, plot_table)


# ---- command line -------------------------------------------------------------------------------


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--domains",
        nargs="+",
        default=list(PAPER),
        help="tabletop domains, or comma-separated tasks of one domain (one cell each)",
    )
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument(
        "--explore_episodes", type=int, default=50, help="episodes juicer-explore keeps per task"
    )
    parser.add_argument("--train_steps", type=int, default=3000)
    parser.add_argument("--eval_episodes", type=int, default=50, help="lerobot-eval episodes per task")
    parser.add_argument(
        "--episode_seconds", type=float, help="evaluation episodes' length (default: the preset's)"
    )
    parser.add_argument("--text_encoder", help="juicer_dp's CLIP text encoder: a Hub id or a local folder")
    add_sampling_argument(parser)
    add_driver_arguments(parser, RESULTS_DIR, Path("outputs/distillation"))
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    from lerobot_juicer.errors import UserError
    from lerobot_juicer.pipeline.recipes import check_text_encoder

    args = parse_args(argv)
    if report_only(args, write_report):
        return
    sizes = (
        args.explore_episodes,
        args.train_steps,
        args.eval_episodes,
        args.episode_seconds,
        args.text_encoder,
        args.sampling,
    )
    try:  # every planned cell is checked before the first one runs
        cells = [make_cell(d, args.robot, seed, *sizes) for d in args.domains for seed in args.seeds]
        todo = [
            c for c in cells if not is_done(args.results_dir / f"{c.name}.json", c.settings, REQUIRED, KIND)
        ]
        for cell in todo:  # a multi-task cell's text encoder must load: before any cell's minutes
            if cell.settings["text_encoder"]:
                check_text_encoder(cell.pipeline.sizes().text_encoder)
    except (ValueError, UserError) as e:
        sys.exit(f"error: {e}")
    try:
        for cell in cells:
            if cell not in todo:
                print(f"{cell.name}: done earlier, skipped")
        for cell in todo:
            print(f"{cell.name}: {headline(run_cell(cell, args.results_dir, args.output_dir, args.commit))}")
    except GitError as e:
        sys.exit(f"error: {e} (the result file is written; commit it by hand)")


if __name__ == "__main__":
    main()
