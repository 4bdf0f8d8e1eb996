"""juicer-demos throughput: the writer's overhead and worker scaling, measured in one run.

    .venv/bin/python benchmarks/bench_writer.py --episodes 4

Rows: the same scripted episodes (the quickstart's SO-100 peg-in-hole expert, 2 cameras) recorded
without writing (simulation + rendering only), through the shared writer with 1 worker, and with 2
workers. Targets (issue 5): writer overhead <= 10 %; 2 workers >= 1.8x one worker.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--image_size", type=int, default=96)
    args = parser.parse_args()

    import logging

    logging.getLogger("lerobot").setLevel(logging.WARNING)
    from lerobot_juicer.datagen.demos import env_kwargs_for_generation
    from lerobot_juicer.datagen.quickstart import PegWaypointFactory
    from lerobot_juicer.datagen.runner import GenerationConfig, generate
    from lerobot_juicer.datagen.sources import ExpertSource
    from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole", observation_height=args.image_size, observation_width=args.image_size
    )
    kwargs = env_kwargs_for_generation(env_cfg)
    source = ExpertSource(PegWaypointFactory())

    env = JuicerAssemblyEnv(**kwargs)
    source(env, seed=0, index=0)  # warm-up: renderer, IK
    start, frames = time.perf_counter(), 0
    for i in range(args.episodes):
        frames += len(source(env, seed=i, index=i))
    no_write = frames / (time.perf_counter() - start)

    rows = [("record only (no writer)", no_write)]
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            gen = GenerationConfig(
                num_episodes=args.episodes * workers,
                num_workers=workers,
                repo_id="bench/w",
                root=Path(tmp) / "ds",
                keep_failures=True,
                max_attempts=1,
            )
            t = time.perf_counter()
            report = generate(gen, kwargs, env_cfg.dataset_features(), 30, "so100_follower", source, "bench")
            wall = time.perf_counter() - t  # includes worker start-up, the merge and the card
            rows.append((f"juicer-demos writer, {workers} worker(s)", report.frames / wall))
    print(f"SO-100 peg_in_hole, 2 cameras at {args.image_size}px, {args.episodes} episodes per worker")
    print(f"{'configuration':<34} | {'frames/s':>9} | ratio")
    for name, fps in rows:
        print(
            f"{name:<34} | {fps:>9.1f} | {fps / rows[0][1]:.2f} of record-only, {fps / rows[1][1]:.2f} of 1 worker"
        )


if __name__ == "__main__":
    main()
