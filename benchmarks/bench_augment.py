"""Augmentation yield and speed: accepted / attempted and accepted frames/s for one worker.

    .venv/bin/python benchmarks/bench_augment.py --task peg_in_hole --robot so100 --demos 3 --augment 20
    .venv/bin/python benchmarks/bench_augment.py --task one_leg --robot panda --demos 2 --augment 20
    .venv/bin/python benchmarks/bench_augment.py --task one_leg --screw --demos 1 --augment 16 --reach_draws 1

`--screw` builds the task with its screw threads; `--reach_draws` is `--perturbation.reach_draws` (perturbations
drawn per candidate until one's path is within reach; 1: the first draw is the candidate's).

Makes scripted demonstrations, annotates bottlenecks automatically, augments, and prints the table.
Target (issue 6): accepted / attempted >= 70 %.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="peg_in_hole")
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--demos", type=int, default=3)
    parser.add_argument("--augment", type=int, default=20)
    parser.add_argument("--image_size", type=int, default=96)
    parser.add_argument("--screw", action="store_true", help="the task with its screw threads")
    parser.add_argument("--reach_draws", type=int, default=None, help="default: PerturbationConfig's")
    args = parser.parse_args()
    logging.getLogger("lerobot").setLevel(logging.WARNING)

    from lerobot_juicer.datagen.annotation.flags import load_dataset, propose_bottlenecks, write_bottlenecks
    from lerobot_juicer.datagen.augmentation.augment import AugmentConfig, PerturbationConfig
    from lerobot_juicer.datagen.augmentation.augment import run as augment
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, DatasetRef
    from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset
    from lerobot_juicer.datagen.demos import DemosConfig
    from lerobot_juicer.datagen.demos import run as demos
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "demos"
        env_cfg = JuicerAssemblyEnvConfig(
            task=args.task,
            robot=args.robot,
            observation_height=args.image_size,
            observation_width=args.image_size,
            screw=args.screw,
        )
        made = demos(
            DemosConfig(
                env=env_cfg, dataset=DatasetConfig(repo_id="bench/demos", root=root, num_episodes=args.demos)
            )
        )
        if made.episodes_written == 0:
            print(f"no successful {args.task} demonstrations on {args.robot}: nothing to augment")
            return
        dataset = load_dataset("bench/demos", root)
        marks = propose_bottlenecks(dataset, env_from_dataset(root, obs_type="state"))
        write_bottlenecks(dataset, marks)
        perturbation = PerturbationConfig()
        if args.reach_draws is not None:
            perturbation.reach_draws = args.reach_draws
        t = time.perf_counter()
        report = augment(
            AugmentConfig(
                input=DatasetRef(repo_id="bench/demos", root=root),
                dataset=DatasetConfig(repo_id="bench/aug", root=Path(tmp) / "aug", num_episodes=args.augment),
                perturbation=perturbation,
                max_attempts=1,
            )
        )
        wall = time.perf_counter() - t
    threads = ", screw threads" if args.screw else ""
    print(
        f"{args.task}{threads} on {args.robot}: {made.episodes_written} demos, "
        f"{sum(map(len, marks.values()))} bottlenecks, up to {perturbation.reach_draws} perturbation draws"
    )
    print(f"{'accepted':>8} | {'attempted':>9} | {'rate':>5} | {'accepted frames/s (1 worker)':>28}")
    accepted_frames = report.frames  # frames of written (accepted) episodes
    print(
        f"{report.successes:>8} | {report.attempts:>9} | {report.success_rate:>5.0%} | {accepted_frames / wall:>28.1f}"
    )
    if report.failure_reasons:
        print("rejections:", report.failure_reasons)


if __name__ == "__main__":
    main()
