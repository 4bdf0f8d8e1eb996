"""Scripted-expert benchmark: success rate, episode length and planning time per robot × task.

    .venv/bin/python benchmarks/bench_experts.py --seeds 10 [--robots so100 koch] [--tasks peg_in_hole] [--screw]
    .venv/bin/python benchmarks/bench_experts.py --seeds 10 --tasks round_table --robots so100 --per_seed
    .venv/bin/python benchmarks/bench_experts.py --first_seed 36 --seeds 248 --tasks peg_in_hole --robots so100

Runs state-only envs (no rendering) through `ExpertProducer`, the path `juicer-demos` records with: an
episode succeeds when its last frame has the part assembled, released and at rest. A `PlanningFailed`
counts as a failed episode, reported separately. `--per_seed` also prints each episode's outcome: what the
task's check found unmet at its end, or why no plan was found.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lerobot_juicer.datagen.demos import ScriptedExpertFactory
from lerobot_juicer.datagen.experts.pick_and_insert import EXPERTS
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import ROBOTS


def run_cell(
    task: str, robot: str, seeds: list[int], noise: float, options: dict, per_seed: bool = False
) -> dict:
    env = JuicerEnv(task=task, robot=robot, obs_type="state", task_options=options)
    seconds = type(env.task_impl).time_limit(**options)
    producer = ExpertProducer(ScriptedExpertFactory(task, noise), max_steps=int(seconds * env.options.fps))
    ok, lengths, plan_times, no_plan = [], [], [], 0
    begin = time.perf_counter()
    for seed in seeds:
        try:
            episode = producer(env, seed)
        except PlanningFailed as err:
            no_plan += 1
            ok.append(False)
            plan_times.append(producer._expert.planning_time)
            if per_seed:
                print(f"  {task} {robot} seed {seed}: no plan ({err})", flush=True)
            continue
        ok.append(episode.success)
        if per_seed:
            unmet = "; ".join(env.task_impl.unmet(env)) or "assembled, not let go or not at rest"
            outcome = "success" if episode.success else unmet
            print(f"  {task} {robot} seed {seed}: {len(episode)} frames, {outcome}", flush=True)
        lengths.append(len(episode))
        plan_times.append(producer._expert.planning_time)
    return {
        "success": float(np.mean(ok)),
        "length": float(np.mean(lengths)) if lengths else float("nan"),
        "plan_s": float(np.mean(plan_times)) if plan_times else float("nan"),
        "no_plan": no_plan,
        "wall_s": time.perf_counter() - begin,
    }


def _seed_list(seeds: list[int]) -> str:
    contiguous = len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1))
    return f"{seeds[0]}–{seeds[-1]}" if contiguous else ", ".join(map(str, seeds))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=10, help="seeds FIRST_SEED … FIRST_SEED+SEEDS-1")
    parser.add_argument(
        "--first_seed", type=int, default=0, help="e.g. past the seeds the experts were tuned on (0-35)"
    )
    parser.add_argument(
        "--only_seeds", type=int, nargs="+", help="these seeds instead (rerun a cell's misses)"
    )
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--tasks", nargs="+", default=list(EXPERTS))
    parser.add_argument("--noise", type=float, default=0.0)
    parser.add_argument("--screw", action="store_true", help="tasks with threads screwed (--env.screw=true)")
    parser.add_argument("--per_seed", action="store_true", help="print every episode's outcome")
    args = parser.parse_args()
    options = {"screw": True} if args.screw else {}
    seeds = args.only_seeds or list(range(args.first_seed, args.first_seed + args.seeds))
    header = (
        f"{'task':<12} {'robot':<6} {'success':>8} {'no plan':>8} {'mean len':>9} {'plan s':>7} {'wall s':>7}"
    )
    print(
        f"seeds {_seed_list(seeds)} per cell, randomness=low, joint actions, noise={args.noise}, screw={args.screw}"
    )
    print(header)
    print("-" * len(header))
    for task in args.tasks:
        for robot in args.robots:
            r = run_cell(task, robot, seeds, args.noise, options, args.per_seed)
            print(
                f"{task:<12} {robot:<6} {r['success']:>8.0%} {r['no_plan']:>8d} {r['length']:>9.0f} "
                f"{r['plan_s']:>7.2f} {r['wall_s']:>7.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
