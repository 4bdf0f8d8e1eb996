"""juicer-demos throughput: the writer's overhead and worker scaling, measured in one run.

    .venv/bin/python benchmarks/bench_writer.py --episodes 4

Rows: the same scripted episodes (the quickstart's SO-100 peg-in-hole expert, 2 cameras) recorded
without writing (simulation + rendering only), through the shared writer with 1 worker, and with 2
workers. Targets (issue 5): writer overhead <= 10 %; 2 workers >= 1.8x one worker. Above the table,
the CPU each frame costs to record and to write: when writing costs about as much as recording, one
worker on two cores cannot hide it and two workers cannot both record and write at full speed, so the
two targets can be met together only with spare cores.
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
    start, cpu = time.perf_counter(), time.process_time()
    episodes = [source(env, seed=i, index=i) for i in range(args.episodes)]
    frames = sum(len(e) for e in episodes)
    no_write = frames / (time.perf_counter() - start)
    costs = [("record (simulate + render)", time.process_time() - cpu)]
    costs += _writer_costs(episodes, env_cfg.dataset_features())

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
    print(f"CPU per frame, one process ({frames} frames): what one worker must fit on its cores")
    for name, seconds in costs:
        print(f"  {name:<40} {1000 * seconds / frames:6.2f} ms")
    print(f"SO-100 peg_in_hole, 2 cameras at {args.image_size}px, {args.episodes} episodes per worker")
    print(f"{'configuration':<34} | {'frames/s':>9} | ratio")
    for name, fps in rows:
        print(
            f"{name:<34} | {fps:>9.1f} | {fps / rows[0][1]:.2f} of record-only, {fps / rows[1][1]:.2f} of 1 worker"
        )


def _writer_costs(episodes, features) -> list[tuple[str, float]]:
    """CPU seconds (all threads) of writing the recorded episodes as parts, then merging them."""
    from lerobot_juicer.datagen.writer import DatasetSpec, WorkDir, merge, provenance_features, write_part

    state_size = len(episodes[0].frames[0].sim_state)
    spec = DatasetSpec("bench/w", 30, {**features, **provenance_features(state_size)}, "so100_follower")
    with tempfile.TemporaryDirectory() as tmp:
        work = WorkDir(Path(tmp) / "ds")
        work.prepare(resume=False, overwrite=False)
        cpu = time.process_time()
        parts = [write_part(spec, work, i, e, {}) for i, e in enumerate(episodes)]
        written = time.process_time() - cpu
        merge("bench/w", parts, Path(tmp) / "merged")
        merged = time.process_time() - cpu - written
    return [
        ("write parts (LeRobot add_frame..finalize)", written),
        ("merge parts (aggregate_datasets)", merged),
    ]


if __name__ == "__main__":
    main()
