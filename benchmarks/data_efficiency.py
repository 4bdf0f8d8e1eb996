"""JUICER Fig. 4/5 at CPU scale: DP-BC with 10 demos, +TA, +CI, +TA&CI, and DP-BC with 50 demos.

    .venv/bin/python benchmarks/data_efficiency.py --task peg_in_hole --seeds 0 1 2 --eval_episodes 50

Each condition is a `juicer-pipeline` run with the quick preset's policy and training sizes; augmentation
(TA) and collect-and-infer (CI) are switched by their episode counts. Every condition's success is its
final evaluation, after the second training round: without CI that round fine-tunes on the same data,
so all conditions get the same number of training steps and CI is not credited for extra training.
Runs resume (each is a resumable pipeline folder), so an interrupted benchmark continues where it
stopped; `--conditions` picks a subset. Prints mean and max success per condition over the seeds.
Expect about 15 minutes per condition and seed on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

CONDITIONS = {
    "DP-BC, 10 demos": {"demos": 10, "augment": 0, "harvest_episodes": 0},
    "+TA": {"demos": 10, "harvest_episodes": 0},
    "+CI": {"demos": 10, "augment": 0},
    "+TA&CI": {"demos": 10},
    "DP-BC, 50 demos": {"demos": 50, "augment": 0, "harvest_episodes": 0},
}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="peg_in_hole")
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--eval_episodes", type=int, default=50)
    parser.add_argument("--output_dir", type=Path, default=Path("outputs/data_efficiency"))
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)

    from lerobot_juicer.pipeline.loop import PipelineConfig, PipelineEnvConfig, run

    results: dict[str, list[float]] = {}
    for name in args.conditions:
        overrides = CONDITIONS[name]
        for seed in args.seeds:
            slug = name.replace(" ", "").replace(",", "_").replace("&", "and").replace("+", "plus")
            cfg = PipelineConfig(
                env=PipelineEnvConfig(task=args.task, robot=args.robot),
                preset="quick",
                seed=seed,
                eval_episodes=args.eval_episodes,
                output_dir=args.output_dir / f"{slug}_s{seed}",
                **overrides,
            )
            state = run(cfg)
            results.setdefault(name, []).append(100 * state["eval_2"]["success"])
            print(f"{name} seed {seed}: {results[name][-1]:.0f}%")
    print(
        f"\n{args.task} on {args.robot}, quick preset, {args.eval_episodes} evaluation episodes, seeds {args.seeds}"
    )
    print(f"{'condition':<18} | {'mean success':>12} | {'max success':>11}")
    for name, values in results.items():
        print(f"{name:<18} | {sum(values) / len(values):>11.1f}% | {max(values):>10.1f}%")


if __name__ == "__main__":
    main()
