"""juicer-demos throughput: the writer's overhead and worker scaling, measured in one run.

    .venv/bin/python benchmarks/bench_writer.py --episodes 16                  # waypoint expert
    .venv/bin/python benchmarks/bench_writer.py --episodes 8 --source=expert   # juicer-demos' own expert

Rows: the same SO-100 peg-in-hole episodes (2 cameras) recorded without writing (simulation +
rendering, and planning for the OMPL expert), then through juicer-demos' writer with 1 and 2 workers,
for LeRobot's default camera codec (AV1) and for h264 (`--rgb_encoder.vcodec=h264
--rgb_encoder.preset=veryfast`). Targets (issue 5): writer overhead <= 10 %; 2 workers >= 1.8x one
worker. `waypoints` is the cheapest source there is, so the writer's share is the largest it gets.

Above the table: the CPU each frame costs to record and to write, and the most frames/s the machine's
cores allow when every core is busy (cores / CPU per frame). Each worker writes in a process of its
own, so one worker already uses two cores: on a 2-core machine two workers can only add what that
ceiling leaves.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

CODECS = {
    "AV1 (default)": {},
    "h264 veryfast": {"vcodec": "h264", "preset": "veryfast"},
}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=4, help="episodes per worker and configuration")
    parser.add_argument("--image_size", type=int, default=96)
    parser.add_argument("--source", choices=("waypoints", "expert"), default="waypoints")
    args = parser.parse_args()

    import logging

    logging.getLogger("lerobot").setLevel(logging.WARNING)
    from lerobot.configs.video import RGBEncoderConfig

    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate
    from lerobot_juicer.datagen.demos import ScriptedExpertFactory
    from lerobot_juicer.datagen.experts.peg_waypoints import PegWaypointFactory
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
    from lerobot_juicer.envs.env import JuicerEnv

    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole", observation_height=args.image_size, observation_width=args.image_size
    )
    kwargs = env_cfg.generation_kwargs()
    factory = PegWaypointFactory() if args.source == "waypoints" else ScriptedExpertFactory("peg_in_hole")
    source = ExpertProducer(factory)

    env = JuicerEnv(**kwargs)
    source(env, seed=0, index=0)  # warm-up: renderer, IK
    start, cpu = time.perf_counter(), time.process_time()
    episodes = [source(env, seed=i, index=i) for i in range(args.episodes)]
    frames = sum(len(e) for e in episodes)
    no_write = frames / (time.perf_counter() - start)
    record_cpu = (time.process_time() - cpu) / frames
    costs = {
        name: _writer_cpu(episodes, env_cfg.dataset_features(), RGBEncoderConfig(**o))
        for name, o in CODECS.items()
    }

    rows = [("record only (no writer)", no_write)]
    for codec, options in CODECS.items():
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as tmp:
                dataset = DatasetConfig(
                    repo_id="bench/w",
                    root=Path(tmp) / "ds",
                    num_episodes=args.episodes * workers,
                    rgb_encoder=RGBEncoderConfig(**options),
                )
                gen = GenerationConfig(
                    dataset=dataset, num_workers=workers, keep_failures=True, max_attempts=1
                )
                t = time.perf_counter()
                report = generate(
                    gen, kwargs, env_cfg.dataset_features(), 30, "so100_follower", source, "bench"
                )
                wall = time.perf_counter() - t  # includes process start-up, the merge and the card
                rows.append((f"{codec}, {workers} worker(s)", report.frames / wall))

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"CPU per frame, all threads ({frames} frames, {args.source} source); {cores} cores")
    print(f"  {'record (plan, simulate, render)':<44} {1000 * record_cpu:6.2f} ms")
    for codec, (write, merge) in costs.items():
        ceiling = cores / (record_cpu + write + merge)
        print(
            f"  {codec + ': write parts, merge':<44} {1000 * write:6.2f} + {1000 * merge:.2f} ms"
            f"  -> all cores busy: at most {ceiling:.0f} frames/s"
        )
    print(f"SO-100 peg_in_hole, 2 cameras at {args.image_size}px, {args.episodes} episodes per worker")
    print(f"{'configuration':<34} | {'frames/s':>9} | ratio")
    one_worker = {}
    for name, fps in rows:
        codec = name.split(",")[0]
        one_worker.setdefault(codec, fps)
        scaling = f", {fps / one_worker[codec]:.2f}x its 1 worker" if "2 worker" in name else ""
        print(f"{name:<34} | {fps:>9.1f} | {fps / rows[0][1]:.2f} of record-only{scaling}")


def _writer_cpu(episodes, features, rgb_encoder) -> tuple[float, float]:
    """CPU seconds per frame (all threads) of writing the recorded episodes as parts, then merging them."""
    from lerobot_juicer.datagen.dataset.writer import (
        DatasetSpec,
        WorkDir,
        merge,
        provenance_features,
        write_part,
    )

    state_size = len(episodes[0].frames[0].sim_state)
    features = {**features, **provenance_features(state_size)}
    spec = DatasetSpec("bench/w", 30, features, "so100_follower", rgb_encoder=rgb_encoder)
    frames = sum(len(e) for e in episodes)
    with tempfile.TemporaryDirectory() as tmp:
        work = WorkDir(Path(tmp) / "ds")
        work.prepare(resume=False, overwrite=False)
        cpu = time.process_time()
        parts = [write_part(spec, work, i, e, {}) for i, e in enumerate(episodes)]
        written = time.process_time() - cpu
        merge("bench/w", parts, Path(tmp) / "merged")
        merged = time.process_time() - cpu - written
    return written / frames, merged / frames


if __name__ == "__main__":
    main()
