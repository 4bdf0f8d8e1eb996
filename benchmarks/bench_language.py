"""Does `lerobot-train --policy.type=juicer_dp` learn to follow two nearly parallel instructions?

    .venv/bin/python benchmarks/bench_language.py --steps 300 --batch_size 4
    .venv/bin/python benchmarks/bench_language.py --steps 300 --batch_size 4 --preset juicer_dp_cpu \
        --variant cpu=

On the two-task dataset of `lerobot_juicer.testing.two_task` (same states for both tasks, actions +0.75
for one instruction and -0.75 for the other, instructions whose random-CLIP embeddings have cosine
about 0.99), each variant is one real `lerobot-train` run with the policy's defaults plus what any CPU
user passes (device, steps, batch size, output dir, a local text encoder) and the variant's own flags.
Each checkpoint is then loaded as lerobot-eval loads it and reports, per task, the mean action over 16
states (same states and same sampling noise for both tasks): the gap between the two means is 1.5 for
a policy that follows the instruction and 0 for one that ignores it. Also reported: the median
`updt_s` of lerobot-train's log (forward, backward and optimiser step) and the wall time of the run.
"""

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lerobot_juicer.configs import config_path
from lerobot_juicer.testing.two_task import (
    TARGET,
    TASK_A,
    TASK_B,
    per_task_mean_actions,
    write_parallel_clip,
    write_two_task_dataset,
)

REPO_ID = "local/two_task"
# Variants run without --variant: the defaults, the former defaults (noise prediction, raw text, full
# warm-up), and the defaults with either the objective or the text standardisation undone.
FORMER = (
    "--policy.prediction_type=epsilon --policy.standardize_text=false "
    "--policy.scheduler_max_warmup_fraction=1000"
)
DEFAULT_VARIANTS = [
    "defaults=",
    f"former_defaults={FORMER}",
    "sample_raw_text=--policy.standardize_text=false",
    "epsilon_standardised=--policy.prediction_type=epsilon",
]


def train_args(
    root: Path, clip: Path, out: Path, steps: int, batch_size: int, preset: str | None
) -> list[str]:
    """`lerobot-train` with juicer_dp's defaults (or a shipped config's) and the flags any CPU run passes."""
    policy = f"--config_path={config_path(preset)}" if preset else "--policy.type=juicer_dp"
    return [
        str(Path(sys.executable).parent / "lerobot-train"),
        policy,
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        f"--policy.text_encoder={clip}",
        f"--dataset.repo_id={REPO_ID}",
        f"--dataset.root={root}",
        f"--output_dir={out}",
        f"--steps={steps}",
        f"--save_freq={steps}",
        f"--batch_size={batch_size}",
        "--num_workers=0",
        "--log_freq=10",
        "--wandb.enable=false",
    ]


def run_variant(args: list[str], out: Path, steps: int) -> dict:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    start = time.perf_counter()
    result = subprocess.run(args, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if result.returncode:
        raise SystemExit(f"lerobot-train failed:\n{result.stderr[-4000:]}")
    log = result.stdout + result.stderr
    update_s = [float(x) for x in re.findall(r"updt_s:([0-9.]+)", log)]
    means = per_task_mean_actions(out / "checkpoints" / f"{steps:06d}" / "pretrained_model")
    return {
        "mean_a": means[TASK_A],
        "mean_b": means[TASK_B],
        "gap": means[TASK_A] - means[TASK_B],
        "updt_s": statistics.median(update_s[1:]) if len(update_s) > 1 else float("nan"),
        "wall_s": wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--batch_size", type=int, default=16)
    parser.add_argument(
        "--variant",
        action="append",
        default=None,
        help="NAME=FLAGS (space-separated lerobot-train flags added to the defaults); repeatable; "
        "without it: the defaults, the former defaults and each change alone",
    )
    parser.add_argument(
        "--preset", default=None, help="a shipped config (juicer-config) instead of the defaults"
    )
    parser.add_argument("--work_dir", type=Path, default=None, help="keeps the dataset and text encoder")
    args = parser.parse_args()
    variants = [v.partition("=") for v in (args.variant or DEFAULT_VARIANTS)]
    work = args.work_dir or Path(tempfile.mkdtemp(prefix="bench_language_"))
    root, clip = work / "dataset", work / "clip"
    if not root.exists():
        write_two_task_dataset(root, REPO_ID)
    if not clip.exists():
        write_parallel_clip(clip)
    print(
        f"targets: {TASK_A!r} +{TARGET}, {TASK_B!r} -{TARGET}; {args.steps} steps, batch {args.batch_size}, "
        f"{args.preset or 'defaults'}"
    )
    print(f"{'variant':<24} {'mean A':>8} {'mean B':>8} {'gap':>7} {'updt_s':>7} {'wall_s':>7}  flags")
    for name, _, flags in variants:
        out = Path(tempfile.mkdtemp(prefix=f"{name}_", dir=work)) / "run"
        base = train_args(root, clip, out, args.steps, args.batch_size, args.preset)
        row = run_variant([*base, *flags.split()], out, args.steps)
        print(
            f"{name:<24} {row['mean_a']:>+8.3f} {row['mean_b']:>+8.3f} {row['gap']:>7.3f} "
            f"{row['updt_s']:>7.3f} {row['wall_s']:>7.1f}  {flags}",
            flush=True,
        )


if __name__ == "__main__":
    main()
