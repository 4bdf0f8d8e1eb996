"""Oracle exploration: successes per task × robot over seeds, with verify & retry (or without).

    .venv/bin/python benchmarks/explore_oracle.py --seeds 10 [--robots panda so100] [--tasks balance]
        [--no-retry] [--workers 2]

Each episode is `ExploreProducer` with the hand-written plan of its task (`explore/oracle.py`) on a
state-only env, seeds 0..N-1: what the executor and the skills achieve when planning is perfect (the
paper's Table 3 separation of execution from planning errors). An episode succeeds by the task's own
check. Columns: successes / tries, the mean simulated seconds of a successful episode, the mean retries
per episode, and the CPU seconds of this process per episode (planning and simulation; the machine's
load does not change it as it does wall-clock time); the most common failure reason follows.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.explore.oracle import tasks_with_plans


def run_cell(task: str, robot: str, seeds: int, retry: bool) -> dict:
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.explore.executor import ExploreProducer

    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    producer = ExploreProducer(retry=retry)
    wins, sim, retries, cpu, reasons = 0, [], [], [], Counter()
    for seed in range(seeds):
        begin = time.process_time()
        episode = producer(env, seed)
        cpu.append(time.process_time() - begin)
        retries.append(episode.metadata["retries"])
        if episode.success:
            wins += 1
            sim.append(episode.metadata["sim_seconds"])
        else:
            reasons[episode.metadata.get("failure_reason", "?")[:70]] += 1
    env.close()
    return {
        "task": task,
        "robot": robot,
        "wins": wins,
        "tries": seeds,
        "sim_s": float(np.mean(sim)) if sim else float("nan"),
        "retries": float(np.mean(retries)),
        "cpu_s": float(np.mean(cpu)),
        "failure": reasons.most_common(1)[0][0] if reasons else "",
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--tasks", nargs="+", default=None, help="default: every task with a plan")
    parser.add_argument("--no-retry", action="store_true", help="one pass through the tree (the baseline)")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    tasks = args.tasks or tasks_with_plans()
    cells = [(t, r, args.seeds, not args.no_retry) for t in tasks for r in args.robots]
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        rows = []
        for row in pool.map(run_cell, *zip(*cells, strict=True)):
            rows.append(row)
            print(f"done {row['task']} {row['robot']}: {row['wins']}/{row['tries']}", flush=True)
    mode = "without retry" if args.no_retry else "with verify & retry"
    print(f"oracle exploration {mode}, seeds 0-{args.seeds - 1}")
    print(
        f"{'task':<28} {'robot':<6} {'success':>9} {'sim s/success':>14} {'retries':>8} {'cpu s':>7}  most common failure"
    )
    for row in rows:
        print(
            f"{row['task']:<28} {row['robot']:<6} {row['wins']:>4}/{row['tries']:<4} {row['sim_s']:>14.1f} "
            f"{row['retries']:>8.1f} {row['cpu_s']:>7.1f}  {row['failure']}"
        )


if __name__ == "__main__":
    main()
