"""Result files of the benchmark drivers that run one cell at a time (`data_efficiency.py`,
`distillation.py`): one JSON file per finished cell with its settings, result and provenance, written
atomically, skipped on a rerun when its settings match, refused naming the field when they do not, and
optionally committed alone. Also the Wilson interval their tables give."""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import logging
import math
import os
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
Z_95 = 1.959963984540054  # standard normal quantile of 0.975


class MixedResultsError(ValueError):
    """Result files that must not be pooled or overwritten: their settings differ."""


class GitError(RuntimeError):
    """`--commit` could not commit a finished cell's file (the file itself is written)."""


def code_digest(source: str) -> str:
    """Digest of Python code as parsed: comments, docstrings and formatting do not change it."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        first = body[0] if isinstance(body, list) and body else None
        if isinstance(first, ast.Expr) and isinstance(getattr(first.value, "value", None), str):
            node.body = body[1:]
    return hashlib.sha256(ast.dump(tree).encode()).hexdigest()[:12]


def module_digest(obj) -> str:
    """`code_digest` of the module that defines `obj` (a class or function)."""
    import inspect

    return code_digest(inspect.getsource(sys.modules[obj.__module__]))


def package_digest(package: str) -> str:
    """`code_digest` of every module of `package` (a dotted name), by module name: the same code gives the
    same digest in any checkout."""
    import importlib
    import importlib.util
    import pkgutil

    root = importlib.import_module(package)
    names = [package] + sorted(m.name for m in pkgutil.walk_packages(root.__path__, package + "."))
    digests = {}
    for name in names:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.origin and spec.origin.endswith(".py"):
            digests[name] = code_digest(Path(spec.origin).read_text())
    return settings_digest(digests)


def settings_digest(settings: dict) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:10]


def first_difference(stored: dict, current: dict, defaults: Mapping | None = None) -> str | None:
    """'field: stored value vs current value' for the first setting that differs, or None. A field one
    side lacks reads as its value in `defaults` (settings added after files were written), else absent."""
    defaults = defaults or {}
    for key in [*stored, *(k for k in current if k not in stored)]:
        a, b = (d.get(key, defaults.get(key, "absent")) for d in (stored, current))
        if a != b:
            return f"{key}: {a!r} vs {b!r}"
    return None


def check_poolable(cells: list[tuple[str, dict]], row: str, defaults: Mapping | None = None) -> None:
    """Refuses (name, record) cells of one table row that differ in a setting other than the seed, or
    repeat a seed; `row` names what the row is (a condition, a domain) in the message."""
    (first_name, first), *rest = cells
    seeds = [first["settings"]["seed"]]
    for name, record in rest:
        diff = first_difference(
            {**first["settings"], "seed": None}, {**record["settings"], "seed": None}, defaults
        )
        if diff:
            raise MixedResultsError(f"{first_name} and {name} differ in {diff}; they cannot be pooled")
        if record["settings"]["seed"] in seeds:
            raise MixedResultsError(f"{name} repeats seed {record['settings']['seed']} of its {row}")
        seeds.append(record["settings"]["seed"])


def read_record(path: Path, required: Mapping[str, tuple[str, ...]], kind: str) -> dict:
    """The record in `path`; a file that is not JSON or lacks a `required` part.key is refused."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{path} is not a {kind} result file ({e})") from e
    missing = [
        f"{part}.{key}"
        for part, keys in required.items()
        for key in keys
        if not isinstance(record, dict) or key not in (record.get(part) or {})
    ]
    if missing:
        raise ValueError(f"{path} is not a {kind} result file (missing {', '.join(missing)})")
    return record


def is_done(
    path: Path,
    settings: dict,
    required: Mapping[str, tuple[str, ...]],
    kind: str,
    defaults: Mapping | None = None,
) -> bool:
    """True when `path` holds this cell's result; raises when it holds a cell run with other settings."""
    if not Path(path).exists():
        return False
    diff = first_difference(read_record(path, required, kind)["settings"], settings, defaults)
    if diff:
        raise MixedResultsError(
            f"{Path(path).name} was run with other settings ({diff}, file vs this run); "
            "move it away or use another --results_dir"
        )
    return True


def write_atomic(path: Path, record: dict) -> None:
    """The file appears whole or not at all: written beside it, flushed, then renamed over it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        f.write(json.dumps(record, indent=1) + "\n")
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def _git(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(cwd), *args], capture_output=True, text=True)


def git_provenance(results_dir: Path) -> dict:
    """The commit of the run that finishes a cell (a resumed cell: of its last run), and whether tracked
    files outside `results_dir` differed from it."""
    head = _git(REPO, "rev-parse", "HEAD")
    if head.returncode != 0:
        return {"git_commit": None, "git_dirty": None}
    pathspec = ["--", "."]
    if Path(results_dir).resolve().is_relative_to(REPO):
        pathspec.append(f":(exclude){Path(results_dir).resolve().relative_to(REPO).as_posix()}")
    status = _git(REPO, "status", "--porcelain", "--untracked-files=no", *pathspec)
    return {"git_commit": head.stdout.strip(), "git_dirty": bool(status.stdout.strip())}


def run_provenance(results_dir: Path) -> dict:
    """`git_provenance` and the CPU threads each LeRobot child ran with (`--threads`): training is not
    bit-reproducible across thread counts."""
    threads = os.environ.get("OMP_NUM_THREADS")
    return {**git_provenance(results_dir), "threads": int(threads) if threads else None}


def commit_file(path: Path, message: str) -> None:
    """Commit `path` alone, in the repository that holds it (other staged changes stay staged);
    nothing to do when it is committed."""
    path = Path(path).resolve()
    status = _git(path.parent, "status", "--porcelain", "--ignored", "--", str(path))
    if status.returncode == 0 and not status.stdout.strip():
        return
    for args in (("add", "--", str(path)), ("commit", "-q", "-m", message, "--", str(path))):
        proc = _git(path.parent, *args)
        if proc.returncode != 0:
            why = (proc.stderr.strip() or proc.stdout.strip() or f"exit {proc.returncode}").splitlines()[0]
            raise GitError(f"git {args[0]} {path.name} failed: {why}")


def wilson_interval(successes: int, episodes: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (no continuity correction)."""
    if episodes <= 0 or not 0 <= successes <= episodes:
        raise ValueError(f"need 0 <= successes <= episodes and episodes > 0, got {successes}/{episodes}")
    p, z2 = successes / episodes, z * z
    denom = 1 + z2 / episodes
    centre = (p + z2 / (2 * episodes)) / denom
    half = z * math.sqrt(p * (1 - p) / episodes + z2 / (4 * episodes**2)) / denom
    # At no success (every success) the bound is exactly 0 (1); rounding must not put it past the rate.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == episodes else min(1.0, centre + half)
    return lo, hi


def pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def write_tables(
    results_dir: Path,
    read: Callable[[Path], dict],
    group: Callable[[dict[str, dict]], dict],
    markdown: Callable[[dict, int], str],
    plot: Callable[[dict, Path], None],
) -> tuple[Path, Path]:
    """`table.md` and `table.png` in `results_dir` from its result files alone: each read, all grouped
    (which refuses mixed settings), then written."""
    records = {p.name: read(p) for p in sorted(Path(results_dir).glob("*.json"))}
    if not records:
        raise ValueError(f"no result files (*.json) in {results_dir}")
    grouped = group(records)
    md, png = Path(results_dir) / "table.md", Path(results_dir) / "table.png"
    md.write_text(markdown(grouped, len(records)))
    plot(grouped, png)
    return md, png


def add_sampling_argument(parser: argparse.ArgumentParser) -> None:
    """`--sampling`: how juicer-explore's skills choose among feasible grasps and placements."""
    from lerobot_juicer.explore.sampling import DEFAULT_SAMPLING, SAMPLING

    parser.add_argument(
        "--sampling",
        default=DEFAULT_SAMPLING,
        choices=sorted(SAMPLING),
        help="how juicer-explore's skills choose among feasible grasps and placements",
    )


def add_driver_arguments(parser: argparse.ArgumentParser, results_dir: Path, output_dir: Path) -> None:
    """The flags every cell-by-cell driver takes: where results and runs go, committing, threads, --report."""
    parser.add_argument("--report", action="store_true", help="write table.md and table.png, run nothing")
    parser.add_argument("--results_dir", type=Path, default=results_dir)
    parser.add_argument("--output_dir", type=Path, default=output_dir)
    parser.add_argument("--commit", action="store_true", help="git-commit each finished cell's file")
    parser.add_argument("--threads", type=int, default=1, help="CPU threads per training/evaluation process")


def report_only(args: argparse.Namespace, write_report: Callable[[Path], tuple[Path, Path]]) -> bool:
    """With --report: write the table and plot from the result files alone and return True (a bad file
    exits with its one-line error). Otherwise set up a run of cells and return False."""
    if args.report:
        try:
            md, png = write_report(args.results_dir)
        except ValueError as e:
            sys.exit(f"error: {e}")
        print(f"wrote {md} and {png}")
        return True
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    os.environ["OMP_NUM_THREADS"] = str(args.threads)  # read by the lerobot-train/-eval children's torch
    return False
