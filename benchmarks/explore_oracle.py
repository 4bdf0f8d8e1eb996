"""Oracle exploration: successes per task × robot over seeds, with verify & retry (or without).

    python benchmarks/explore_oracle.py --seeds 3 [--robots panda so100] [--tasks balance drawer]
        [--no-retry] [--sampling canonical] [--workers 1]
    python benchmarks/explore_oracle.py --table          # the table again, from the results only

Each episode is `ExploreProducer` with the hand-written plan of its task (`explore/oracle.py`) on a
state-only env, seeds 0..N-1: what the executor and the skills achieve when planning is perfect (the
paper's Table 3 separation of execution from planning errors). An episode succeeds by the task's own
check. `--tasks` takes task names or domains.

Every finished cell is written at once to `<results_dir>/<task>__<robot>[__no_retry][__<sampling>].json`
(the sampling style named where it is not the default): one record per
episode (seed, success, simulated seconds, retries, CPU seconds of this process, failure reason), so a
sweep that is stopped keeps its cells and `--table` rebuilds the table from the files. Each file also
says what made it: a digest of the task's code and of the oracle's plans and skills, the git commit (and
whether tracked files differed from it) and the command that reruns the cell. The table is a grid
task × robot of successes/episodes and the mean simulated seconds per episode; the failure reasons follow.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

if not __package__:  # run as `python benchmarks/explore_oracle.py`: its folder's siblings by package
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.result_files import add_sampling_argument, git_provenance, module_digest, write_atomic
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.explore.oracle import tasks_with_plans
from lerobot_juicer.explore.sampling import DEFAULT_SAMPLING, explore_config

RESULTS_DIR = Path(__file__).resolve().parent / "results" / "explore_oracle"


def cell_path(
    results_dir: Path, task: str, robot: str, retry: bool, sampling: str = DEFAULT_SAMPLING
) -> Path:
    style = "" if sampling == DEFAULT_SAMPLING else f"__{sampling}"
    return results_dir / f"{task}__{robot}{'' if retry else '__no_retry'}{style}.json"


def run_cell(
    task: str, robot: str, seeds: list[int], retry: bool, results_dir: Path, sampling: str = DEFAULT_SAMPLING
) -> dict:
    """Run the seeds of one cell and write its record (atomically)."""
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.explore.executor import ExploreProducer

    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    producer = ExploreProducer(retry=retry, config=explore_config(sampling))
    episodes = []
    for seed in seeds:
        begin = time.process_time()
        episode = producer(env, seed)
        episodes.append(
            {
                "seed": seed,
                "success": bool(episode.success),
                "sim_seconds": round(float(episode.metadata["sim_seconds"]), 3),
                "retries": int(episode.metadata["retries"]),
                "cpu_seconds": round(time.process_time() - begin, 2),
                "failure_reason": episode.metadata.get("failure_reason", ""),
            }
        )
    env.close()
    record = {"task": task, "robot": robot, "retry": retry, "sampling": sampling, "episodes": episodes}
    record.update(versions(task), **git_provenance(results_dir))
    record["command"] = rerun_command(task, robot, seeds, retry, sampling)
    write_atomic(cell_path(results_dir, task, robot, retry, sampling), record)
    return record


def versions(task: str) -> dict:
    """Digests of the code an oracle cell ran: the task's module, the plans', the skills' and executor's."""
    from lerobot_juicer.envs.tasks import get_task_class
    from lerobot_juicer.explore import executor, oracle, skills

    return {
        "task_version": module_digest(get_task_class(task)),
        "planner_version": module_digest(oracle.tasks_with_plans),
        "skills_version": module_digest(skills.steps_for),
        "executor_version": module_digest(executor.explore_episode),
    }


def rerun_command(
    task: str, robot: str, seeds: list[int], retry: bool, sampling: str = DEFAULT_SAMPLING
) -> str:
    words = [
        "python",
        "benchmarks/explore_oracle.py",
        "--tasks",
        task,
        "--robots",
        robot,
        "--seeds",
        str(len(seeds)),
    ]
    words += ["--first_seed", str(seeds[0])] if seeds and seeds[0] else []
    words += [] if retry else ["--no-retry"]
    words += [] if sampling == DEFAULT_SAMPLING else ["--sampling", sampling]
    return shlex.join(words)


def load_records(results_dir: Path, retry: bool, sampling: str = DEFAULT_SAMPLING) -> list[dict]:
    """The records of one mode (files from before sampling styles are the default's)."""
    records = [json.loads(p.read_text()) for p in sorted(Path(results_dir).glob("*.json"))]
    return [r for r in records if r["retry"] == retry and r.get("sampling", DEFAULT_SAMPLING) == sampling]


def summary(record: dict) -> tuple[int, int, float]:
    """(successes, episodes, mean simulated seconds per episode)."""
    eps = record["episodes"]
    sim = sum(e["sim_seconds"] for e in eps) / len(eps) if eps else math.nan
    return sum(e["success"] for e in eps), len(eps), sim


def table(records: list[dict], robots: list[str]) -> str:
    """Markdown grid: one row per task (registration order), one column per robot: `wins/n (mean s)`."""
    by_cell = {(r["task"], r["robot"]): r for r in records}
    order = [t for t in tasks_with_plans() if any((t, robot) in by_cell for robot in robots)]
    lines = [
        "| task | " + " | ".join(robots) + " |",
        "|---|" + "---|" * len(robots),
    ]
    wins_total, n_total = dict.fromkeys(robots, 0), dict.fromkeys(robots, 0)
    for task in order:
        cells = []
        for robot in robots:
            if (task, robot) not in by_cell:
                cells.append("–")
                continue
            wins, n, sim = summary(by_cell[task, robot])
            wins_total[robot] += wins
            n_total[robot] += n
            cells.append(f"{wins}/{n} ({sim:.0f} s)")
        lines.append(f"| `{task}` | " + " | ".join(cells) + " |")
    lines.append("| **all** | " + " | ".join(f"**{wins_total[r]}/{n_total[r]}**" for r in robots) + " |")
    return "\n".join(lines)


def failures(records: list[dict]) -> str:
    lines = []
    for r in records:
        for e in r["episodes"]:
            if not e["success"]:
                lines.append(f"{r['task']} {r['robot']} seed {e['seed']}: {e['failure_reason'][:110]}")
    return "\n".join(lines)


def expand_tasks(names: list[str] | None) -> list[str]:
    """Task names, a domain standing for its tasks; unknown names list the choices."""
    from lerobot_juicer.envs.tasks.base import TASKS

    planned = tasks_with_plans()
    if not names:
        return planned
    out = []
    for name in names:
        matches = [t for t in planned if t == name or getattr(TASKS[t], "domain", None) == name]
        if not matches:
            raise SystemExit(f"unknown task or domain {name!r}; choose from: {', '.join(planned)}")
        out += [t for t in matches if t not in out]
    return out


def _run_cells(
    cells: list[tuple[str, str]],
    seeds: list[int],
    retry: bool,
    results_dir: Path,
    workers: int,
    sampling: str,
):
    """Each cell's record as it finishes, in order: in this process for one worker, else in a pool."""
    if workers <= 1:
        for task, robot in cells:
            yield run_cell(task, robot, seeds, retry, results_dir, sampling)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_cell, t, r, seeds, retry, results_dir, sampling) for t, r in cells]
        for future in futures:
            yield future.result()


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 per cell")
    parser.add_argument("--first_seed", type=int, default=0)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--tasks", nargs="+", default=None, help="tasks or domains; default: all planned")
    parser.add_argument("--no-retry", action="store_true", help="one pass through the tree (the baseline)")
    add_sampling_argument(parser)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--results_dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--table", action="store_true", help="print the table from the results; run nothing")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    retry = not args.no_retry
    if not args.table:
        seeds = list(range(args.first_seed, args.first_seed + args.seeds))
        cells = [(t, r) for t in expand_tasks(args.tasks) for r in args.robots]
        for record in _run_cells(cells, seeds, retry, args.results_dir, args.workers, args.sampling):
            wins, n, sim = summary(record)
            print(f"done {record['task']} {record['robot']}: {wins}/{n} ({sim:.0f} s)", flush=True)
    records = load_records(args.results_dir, retry, args.sampling)
    robots = [r for r in ROBOTS if any(rec["robot"] == r for rec in records)]
    mode = ("without retry" if args.no_retry else "with verify & retry") + f", {args.sampling} sampling"
    print(f"\noracle exploration {mode}: successes/episodes (mean simulated seconds per episode)\n")
    print(table(records, robots))
    print("\nfailures:\n" + (failures(records) or "none"))


if __name__ == "__main__":
    main()
