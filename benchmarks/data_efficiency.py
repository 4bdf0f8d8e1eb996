"""JUICER Fig. 4/5 at CPU scale: DP-BC with 10 demos, +TA, +CI, +TA&CI, DP-BC with 50 demos, and two
visuomotor cells, measured one (condition, seed) cell at a time.

    python benchmarks/data_efficiency.py --task peg_in_hole --conditions taci --seeds 0 --eval_episodes 50
    python benchmarks/data_efficiency.py --task one_leg --screw --conditions bc10 --seeds 0
    python benchmarks/data_efficiency.py --report

Each cell is a `juicer-pipeline` run with its condition's preset (`quick`: joints + part poses;
`quick_pixels`: joints + both cameras at 64², no part poses); augmentation (TA) and collect-and-infer
(CI) are switched by their episode counts. A cell's success is its final evaluation, after the second
training round: without CI that round fine-tunes on the same data, so every condition gets the same
number of training steps and CI is not credited for extra training.

A finished cell is written at once, atomically, to `<results_dir>/<task>_<condition>_s<seed>.json`
(`<task>_screwed_…` with `--screw`: the furniture's threads, `--env.screw=true` in every stage)
(`--commit` also commits that file). A rerun skips cells whose file holds the same settings and refuses,
naming the field, a file whose settings differ; a cell stopped midway resumes from its pipeline folder
under `--output_dir`, whose name carries a digest of the settings. `--report` reads the JSON files alone
and writes `table.md` and `table.png` next to them: mean, min and max success over seeds and a 95 %
Wilson interval on the pooled successes of each condition.

Training and evaluation run with `--threads` CPU threads per process (`OMP_NUM_THREADS`, 1 by default), so
that a cell keeps its pace beside other work: torch's threads wait for each other at every operation, and
one of them waiting for a core another process holds stalls them all (README: Data efficiency).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

if not __package__:  # run as `python benchmarks/data_efficiency.py`: its folder's siblings by package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.result_files import (
    REPO,
    GitError,
    add_driver_arguments,
    check_poolable,
    commit_file,
    module_digest,
    package_digest,
    pct,
    read_record,
    report_only,
    run_provenance,
    settings_digest,
    wilson_interval,
    write_atomic,
    write_tables,
)
from benchmarks.result_files import is_done as _is_done

if TYPE_CHECKING:
    from lerobot_juicer.pipeline.loop import PipelineConfig

RESULTS_DIR = REPO / "benchmarks" / "results" / "data_efficiency"
# The scripted experts whose demonstrations every cell starts from; their digest is provenance, not a
# setting (cells run before it was recorded stay poolable).
EXPERTS = "lerobot_juicer.datagen.experts"
# Sizes the hidden debug flags may shrink; a condition's zero (its method switched off) stays zero.
SIZE_FLAGS = ("demos", "augment", "harvest_episodes", "train_steps", "retrain_steps")
# Execution details that do not change what a cell measures, left out of its settings.
NOT_SETTINGS = ("num_workers",)
# Sizes whose None means the task's own value (its episode length), which `task_version` covers.
TASKS_OWN = ("episode_seconds",)
# Settings added after cells were run: a file without one was run at this value.
SETTING_DEFAULTS = {"screw": False, "harvest_attempts": None}


@dataclass(frozen=True)
class Condition:
    label: str
    # A `lerobot_juicer.pipeline.loop.PRESETS` name: observations, policy and training sizes.
    preset: str = "quick"
    # Sizes overriding the preset's; augment=0 switches TA off, harvest_episodes=0 switches CI off.
    sizes: dict[str, int] = field(default_factory=dict)


BC = {"augment": 0, "harvest_episodes": 0}
CONDITIONS: dict[str, Condition] = {
    "bc10": Condition("DP-BC, 10 demos", sizes={"demos": 10, **BC}),
    "ta": Condition("+TA", sizes={"demos": 10, "harvest_episodes": 0}),
    "ci": Condition("+CI", sizes={"demos": 10, "augment": 0}),
    "taci": Condition("+TA&CI", sizes={"demos": 10}),
    # Collect-and-infer JUICER's way: each of the 10 rollout slots is rolled out again after a failure,
    # up to 5 times, so that nearer 10 successes are kept than the 1-4 of 10 plain rollouts.
    "taci_collect": Condition(
        "+TA&CI, up to 5 rollouts per kept one", sizes={"demos": 10, "harvest_attempts": 5}
    ),
    "bc50": Condition("DP-BC, 50 demos", sizes={"demos": 50, **BC}),
    "bc10_pixels": Condition("DP-BC, 10 demos (cameras)", "quick_pixels", {"demos": 10, **BC}),
    "taci_pixels": Condition("+TA&CI (cameras)", "quick_pixels", {"demos": 10}),
}

OBSERVATIONS = {
    "state": "joints + part poses",
    "pixels_agent_pos": "joints + 2 cameras {size}²",
    "pixels_agent_pos_environment_state": "joints + part poses + 2 cameras {size}²",
}


# ---- cell settings and result files -------------------------------------------------------------


def task_version(task: str) -> str:
    """Digest of the code of the task's own module (its parts, sizes, assemblies, layout and success
    terms); the helpers it shares with other tasks are not part of it."""
    from lerobot_juicer.envs.tasks import get_task_class

    return module_digest(get_task_class(task))


@dataclass
class Cell:
    condition: str
    pipeline: PipelineConfig  # its output_dir is set when the cell runs
    settings: dict

    @property
    def name(self) -> str:
        return f"{task_label(self.settings, '_')}_{self.condition}_s{self.settings['seed']}"

    def digest(self) -> str:
        return settings_digest(self.settings)


def task_label(settings: dict, sep: str = " ") -> str:
    """The task as a cell's name and the table say it: `one_leg`, or `one_leg screwed` with threads."""
    screwed = settings.get("screw", SETTING_DEFAULTS["screw"])
    return f"{settings['task']}{sep}screwed" if screwed else settings["task"]


def make_cell(
    condition: str,
    task: str,
    robot: str,
    seed: int,
    eval_episodes: int,
    shrink: dict | None = None,
    screw: bool = False,
) -> Cell:
    """The pipeline config of one cell and its settings: everything its success depends on."""
    from lerobot_juicer.pipeline.loop import PipelineConfig, PipelineEnvConfig

    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; choose one of: {', '.join(CONDITIONS)}")
    cond = CONDITIONS[condition]
    sizes = dict(cond.sizes)
    for key, value in (shrink or {}).items():
        if key not in SIZE_FLAGS:
            raise ValueError(f"--{key} is not a size of a cell; sizes: {', '.join(SIZE_FLAGS)}")
        if sizes.get(key) != 0:
            sizes[key] = value
    cfg = PipelineConfig(
        env=PipelineEnvConfig(task=task, robot=robot, screw=screw),
        preset=cond.preset,
        seed=seed,
        eval_episodes=eval_episodes,
        **sizes,
    )
    resolved = {
        k: v
        for k, v in asdict(cfg.sizes()).items()
        if k not in NOT_SETTINGS and not (k in TASKS_OWN and v is None)
    }
    settings = {
        "condition": condition,
        "seed": seed,
        "task": task,
        "task_version": task_version(task),
        "screw": screw,
        "robot": robot,
        "preset": cond.preset,
        **resolved,
    }
    return Cell(condition, cfg, json.loads(json.dumps(settings)))  # tuples as JSON lists, as read back


REQUIRED = {
    "settings": ("condition", "seed", "task", "task_version", "robot", "obs_type", "eval_episodes"),
    "result": ("successes", "episodes", "demos", "augmentations", "rollouts_kept"),
    "provenance": ("git_commit", "command"),
}


def read_result(path: Path) -> dict:
    return read_record(path, REQUIRED, "data-efficiency")


def is_done(path: Path, settings: dict) -> bool:
    """True when `path` holds this cell's result; raises when it holds a cell run with other settings."""
    return _is_done(path, settings, REQUIRED, "data-efficiency", SETTING_DEFAULTS)


def cell_result(state: dict) -> dict:
    """What a finished pipeline state says about the cell: data it trained on and its final success."""
    final, first = state["eval_2"], state["eval_1"]
    return {
        "successes": round(final["success"] * final["episodes"]),
        "episodes": final["episodes"],
        "round1_successes": round(first["success"] * first["episodes"]),
        "demos": state["demos"]["episodes"],
        "augmentations": state["augment"]["episodes"],
        "rollouts_run": state["harvest"].get("rollouts", 0),
        "rollouts_kept": state["harvest"]["episodes"],
        "training_steps": state["train_1"]["steps"] + state["train_2"]["steps"],
        "training_frames": state["train_2"]["frames"],
    }


def cell_command(cell: Cell, shrink: dict) -> str:
    """The command that reruns exactly this cell (relative to the repository, no local paths)."""
    s = cell.settings
    words = ["python", "benchmarks/data_efficiency.py", "--task", s["task"], "--robot", s["robot"]]
    words += ["--screw"] if s.get("screw") else []
    words += [
        "--conditions",
        cell.condition,
        "--seeds",
        str(s["seed"]),
        "--eval_episodes",
        str(s["eval_episodes"]),
    ]
    for key, value in shrink.items():
        words += [f"--{key}", str(value)]
    return shlex.join(words)


def run_cell(cell: Cell, results_dir: Path, output_dir: Path, shrink: dict, commit: bool) -> dict:
    from lerobot_juicer.pipeline.loop import run

    provenance = run_provenance(results_dir)
    state = run(replace(cell.pipeline, output_dir=output_dir / f"{cell.name}_{cell.digest()}"))
    record = {
        "label": CONDITIONS[cell.condition].label,
        "settings": cell.settings,
        "result": cell_result(state),
        "provenance": {
            **provenance,
            "expert_version": package_digest(EXPERTS),
            "command": cell_command(cell, shrink),
        },
    }
    path = results_dir / f"{cell.name}.json"
    write_atomic(path, record)
    if commit:
        r = record["result"]
        commit_file(path, f"data_efficiency: {cell.name}: {r['successes']}/{r['episodes']} successes")
    return record


# ---- the table ----------------------------------------------------------------------------------


@dataclass
class Row:
    """One condition's cells pooled: every setting but the seed is shared (checked on building)."""

    condition: str
    records: list[dict]

    @property
    def label(self) -> str:
        cond = CONDITIONS.get(self.condition)
        return cond.label if cond else self.records[0].get("label", self.condition)

    @property
    def settings(self) -> dict:
        return self.records[0]["settings"]

    def rates(self) -> list[float]:
        return [r["result"]["successes"] / r["result"]["episodes"] for r in self.records]

    def pooled(self) -> tuple[int, int]:
        return (
            sum(r["result"]["successes"] for r in self.records),
            sum(r["result"]["episodes"] for r in self.records),
        )


def group_rows(records: dict[str, dict]) -> dict[tuple[str, str, str], list[Row]]:
    """Sections (task label, task version, robot) of rows in CONDITIONS order; refuses rows whose cells
    differ in a setting other than the seed, or hold one seed twice."""
    by_row: dict[tuple, dict[str, dict]] = {}
    for name, record in sorted(records.items()):
        s = record["settings"]
        by_row.setdefault((task_label(s), s["task_version"], s["robot"], s["condition"]), {})[name] = record
    order = {c: i for i, c in enumerate(CONDITIONS)}
    sections: dict[tuple[str, str, str], list[Row]] = {}
    for key in sorted(by_row, key=lambda k: (k[:3], order.get(k[3], len(order)), k[3])):
        cells = by_row[key]
        check_poolable(list(cells.items()), "condition", SETTING_DEFAULTS)
        sections.setdefault(key[:3], []).append(Row(key[3], list(cells.values())))
    return sections


def _mean_text(values: list[float]) -> str:
    mean = sum(values) / len(values)
    return f"{mean:.0f}" if len(set(values)) == 1 else f"{mean:.1f}"


def _distinct(values) -> str:
    return " / ".join(dict.fromkeys(str(v) for v in values))


def markdown_table(sections: dict[tuple[str, str, str], list[Row]], n_files: int) -> str:
    lines = [
        f"Generated by `python benchmarks/data_efficiency.py --report` from {n_files} result files.",
        "Success is the final evaluation after both training rounds; the interval is a 95 % Wilson "
        "interval on the successes pooled over seeds.",
        "",
    ]
    for (task, version, robot), rows in sections.items():
        records = [rec for row in rows for rec in row.records]
        steps = _distinct(
            f"{r['settings']['train_steps']} + {r['settings']['retrain_steps']}" for r in records
        )
        commits = _distinct((r["provenance"].get("git_commit") or "unknown")[:7] for r in records)
        lines += [
            f"### {task} on {robot} (task version {version})",
            "",
            f"Training steps {steps}, batch {_distinct(r['settings']['batch_size'] for r in records)}; "
            f"{_distinct(r['settings']['eval_episodes'] for r in records)} evaluation episodes per seed; "
            f"commits {commits}.",
            "",
            "| condition | observations | demos + augmented + rollouts kept | seeds | mean | min | max "
            "| successes | 95 % interval |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for row in rows:
            rates, (k, n) = row.rates(), row.pooled()
            lo, hi = wilson_interval(k, n)
            data = " + ".join(
                _mean_text([rec["result"][key] for rec in row.records])
                for key in ("demos", "augmentations", "rollouts_kept")
            )
            obs = OBSERVATIONS.get(row.settings["obs_type"], row.settings["obs_type"])
            seeds = ", ".join(str(rec["settings"]["seed"]) for rec in row.records)
            lines.append(
                f"| {row.label} | {obs.format(size=row.settings['image_size'])} | {data} | {seeds} "
                f"| {pct(sum(rates) / len(rates))} | {pct(min(rates))} | {pct(max(rates))} "
                f"| {k}/{n} | {pct(lo)} – {pct(hi)} |"
            )
        lines.append("")
    return "\n".join(lines)


def plot_table(sections: dict[tuple[str, str, str], list[Row]], path: Path) -> None:
    """Bars of pooled success per condition with Wilson whiskers and each seed as a dot (JUICER Fig. 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1,
        len(sections),
        figsize=(1.3 + 1.1 * max(len(r) for r in sections.values()), 3.6),
        dpi=120,
        squeeze=False,
        sharey=True,
    )
    for ax, ((task, _, robot), rows) in zip(axes[0], sections.items(), strict=True):
        centres, errors = [], [[], []]
        for row in rows:
            k, n = row.pooled()
            lo, hi = wilson_interval(k, n)
            centres.append(100 * k / n)
            errors[0].append(100 * (k / n - lo))
            errors[1].append(100 * (hi - k / n))
        x = range(len(rows))
        colours = ["#55A868" if r.settings["obs_type"] == "state" else "#4C72B0" for r in rows]
        ax.bar(x, centres, color=colours, alpha=0.85)
        ax.errorbar(x, centres, yerr=errors, fmt="none", ecolor="black", capsize=4, label="95 % Wilson")
        for i, row in enumerate(rows):
            rates = [100 * v for v in row.rates()]
            spread = [i - 0.25 + 0.5 * (j + 0.5) / len(rates) for j in range(len(rates))]
            ax.plot(spread, rates, "o", color="#C44E52", markersize=3, label="seeds" if i == 0 else None)
        ax.set_xticks(list(x), [r.label.replace(", ", ",\n").replace(" (", "\n(") for r in rows], fontsize=7)
        ax.set_title(f"{task} on {robot}", fontsize=9)
        ax.set_ylim(0, 105)
    axes[0][0].set_ylabel("success over pooled seeds (%)")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_report(results_dir: Path) -> tuple[Path, Path]:
    return write_tables(results_dir, read_result, group_rows, markdown_table, plot_table)


# ---- command line -------------------------------------------------------------------------------


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="conditions: " + "; ".join(f"{k} = {c.label}" for k, c in CONDITIONS.items()),
    )
    parser.add_argument("--task", default="peg_in_hole")
    parser.add_argument("--robot", default="so100")
    parser.add_argument(
        "--screw", action="store_true", help="the task with its screw threads (--env.screw=true)"
    )
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--eval_episodes", type=int, default=50)
    add_driver_arguments(parser, RESULTS_DIR, Path("outputs/data_efficiency"))
    for key in SIZE_FLAGS:  # debugging only: shrink every cell (recorded in its settings and command)
        parser.add_argument(f"--{key}", type=int, help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if report_only(args, write_report):
        return
    shrink = {k: getattr(args, k) for k in SIZE_FLAGS if getattr(args, k) is not None}
    try:  # every planned cell is checked before the first one runs
        cells = [
            make_cell(c, args.task, args.robot, seed, args.eval_episodes, shrink, args.screw)
            for c in args.conditions
            for seed in args.seeds
        ]
        todo = [c for c in cells if not is_done(args.results_dir / f"{c.name}.json", c.settings)]
    except ValueError as e:
        sys.exit(f"error: {e}")
    try:
        for cell in cells:
            if cell not in todo:
                print(f"{cell.name}: done earlier, skipped")
                if args.commit:
                    commit_file(args.results_dir / f"{cell.name}.json", f"data_efficiency: {cell.name}")
        for cell in todo:
            r = run_cell(cell, args.results_dir, args.output_dir, shrink, args.commit)["result"]
            print(f"{cell.name}: {r['successes']}/{r['episodes']} successes")
    except GitError as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
