"""The final merge of a generator's parts: all parts at once in index order (what `generate` does) vs
each worker's parts into a shard, then the shards (what it did, which left episodes grouped by worker).

    .venv/bin/python benchmarks/bench_merge.py --episodes 24 --workers 2

The parts are real single-episode LeRobotDatasets (SO-100 peg-in-hole, two 32 px AV1 cameras, 20
frames each) written by the generator's own `write_part`; both merges use LeRobot's `aggregate_datasets`.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from lerobot_juicer.datagen.dataset.writer import DatasetSpec, WorkDir, merge, provenance_features, write_part
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.testing.doubles import HoldPoseFactory


def _parts(folder: Path, episodes: int) -> list[Path]:
    cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", observation_height=32, observation_width=32)
    env = JuicerEnv(**cfg.sim_kwargs())
    features = {**cfg.dataset_features(), **provenance_features(env.state_size)}
    spec = DatasetSpec("bench/merge", cfg.fps, features, "so100_follower")
    work = WorkDir(folder / "ds")
    work.prepare(resume=False, overwrite=True)
    source = ExpertProducer(HoldPoseFactory(20))
    for i in range(episodes):
        write_part(spec, work, i, source(env, seed=i, index=i), {})
    return [work.part_dir(i) for i in range(episodes)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        parts = _parts(folder, args.episodes)
        merge("bench/merge", parts[:2], folder / "warm-up")  # imports and first-call costs, untimed
        for r in range(args.repeats):
            timings = {}
            # Alternating which runs first, so neither always finds the page cache cold.
            for way in ("flat", "two-level") if r % 2 == 0 else ("two-level", "flat"):
                start = time.perf_counter()
                if way == "flat":
                    merge("bench/merge", parts, folder / f"flat-{r}")
                else:
                    shards = [folder / f"shard-{r}-{w}" for w in range(args.workers)]
                    for w, shard in enumerate(shards):
                        merge("bench/merge", parts[w :: args.workers], shard)
                    merge("bench/merge", shards, folder / f"two-level-{r}")
                timings[way] = time.perf_counter() - start
            print(
                f"{args.episodes} parts, {args.workers} workers: all parts in index order "
                f"{timings['flat']:.2f} s; per-worker shards, then the shards {timings['two-level']:.2f} s"
            )


if __name__ == "__main__":
    main()
