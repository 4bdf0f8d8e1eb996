"""Does a dataset's `action` column reproduce its `sim_state` column? Open-loop replays of written datasets.

    .venv/bin/python benchmarks/bench_replay.py --generator explore --task balance --robot so100 --episodes 6
    .venv/bin/python benchmarks/bench_replay.py --generator demos --task peg_in_hole --robot so100 --episodes 6
    .venv/bin/python benchmarks/bench_replay.py --dataset path/to/dataset   # any simulation-recorded one

A generator CLI (`juicer-explore` with the oracle planner, or `juicer-demos`) writes a LeRobotDataset to a
scratch folder; each episode is then loaded back with stock `LeRobotDataset`, the env of its
`meta/juicer_env.json` is set to the episode's first stored state, and the stored float32 actions are
stepped open-loop (`lerobot_juicer.datagen.dataset.replay`). Printed per episode: whether every replayed
state equals the stored one bit for bit, how far any body of the scene got from where the dataset recorded
it (mm), and whether the replay still solves the task. Targets: every episode bit for bit, 0 mm, every
replay solved, i.e. a policy is trained on the motion the scene actually followed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from lerobot_juicer.datagen.dataset.replay import replay_dataset

GENERATORS = {"explore": "juicer-explore", "demos": "juicer-demos"}


def generate(generator: str, task: str, robot: str, episodes: int, root: Path) -> None:
    """A state-only dataset of `episodes` episodes at `root`, written by the generator's own CLI."""
    command = [
        str(Path(sys.executable).parent / GENERATORS[generator]),
        f"--env.task={task}",
        f"--env.robot={robot}",
        "--env.obs_type=state",
        f"--dataset.num_episodes={episodes}",
        f"--dataset.root={root}",
        "--dataset.repo_id=local/replay",
    ]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--generator", choices=sorted(GENERATORS), default="explore")
    parser.add_argument("--task", default="balance")
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--dataset", type=Path, help="replay this dataset instead of generating one")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        root = args.dataset
        if root is None:
            root = Path(scratch) / "dataset"
            generate(args.generator, args.task, args.robot, args.episodes, root)
        replays = replay_dataset(root)
    print(f"{'episode':>7}  {'frames':>6}  {'bit for bit':>11}  {'largest gap (mm)':>16}  solved")
    for r in replays:
        print(f"{r.episode:>7}  {r.frames:>6}  {r.exact!s:>11}  {1e3 * r.largest_gap_m:>16.3f}  {r.solved}")
    n = len(replays)
    print(
        f"bit for bit {sum(r.exact for r in replays)}/{n}, largest gap "
        f"{1e3 * max(r.largest_gap_m for r in replays):.3f} mm, replays solved {sum(r.solved for r in replays)}/{n}"
        f" (targets {n}/{n}, 0 mm, {n}/{n})"
    )


if __name__ == "__main__":
    main()
