"""Seconds per `lerobot-train --policy.type=juicer_dp` step, split into data loading and the update.

    .venv/bin/python benchmarks/bench_train.py --episodes 8 --steps 10 --rounds 3

Two datasets of 8 x 205 frames each are recorded first; `--work_dir` keeps them for the next run.

Two configurations, the README's:

* `cpu`: `--config_path=$(juicer-config juicer_dp_cpu)` on a state-only dataset (`obs_type=state`: joints,
  part poses, no video);
* `64 px, 2 cameras`: the same config plus `--policy.cameras=null --policy.resize_shape=[64,64]
  --policy.crop_ratio=0.875`, on a dataset with both cameras at `--image_size` (AV1 video, as
  juicer-demos writes them by default: joints, no part poses).

Both datasets are recorded first, through the generators' shared runner with the pose-holding test
double as the expert (the timings depend on the data's shapes, not on its motions); `--work_dir` keeps
them for the next run. Each configuration is parsed from lerobot-train's own flags and built with
lerobot-train's functions: dataset, policy, processors, optimiser and scheduler, the EpisodeAwareSampler
DataLoader, accelerate's `prepare`, and `update_policy` for the step. The text encoder is a random
CLIP of ViT-B/32's text size (nothing is downloaded); each task's embedding is cached after its first
batch, so its size hardly matters here.

Per round and configuration, each on a fresh iterator after untimed warm-up batches (with workers: as
many as they fetch ahead, `num_workers * prefetch_factor`, so that a full prefetch queue is not timed
as loading speed): the training loop with
`--num_workers=0` (loader ms per sample = `next(dataloader)` over the batch size: LeRobot's dataset
`__getitem__` and collate; then the preprocessor; then `update_policy`: forward, backward, gradient
clip, optimiser and scheduler step), the same loop with `--num_workers=2` (the loader's workers run
beside the update), and the loader alone with 0 and 2 workers. The configurations alternate round by
round, so that load from other processes hits both alike; every figure is the median of the rounds.
"""

import argparse
import copy
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

IMAGE_FLAGS = ["--policy.cameras=null", "--policy.resize_shape=[64,64]", "--policy.crop_ratio=0.875"]
# name: (dataset recorded for it, lerobot-train flags added to the shared ones)
CONFIGS = {
    "cpu (state-only)": ("state", []),
    "64 px, 2 cameras": ("cameras", IMAGE_FLAGS),
}
# dataset name: env obs_type it is recorded with
DATASETS = {"state": "state", "cameras": "pixels_agent_pos"}  # juicer-demos writes the latter by default
WORKERS = (0, 2)


def record_dataset(root: Path, obs_type: str, args) -> Path:
    """A small LeRobotDataset of pose-holding episodes, written by the shared runner (kept if present)."""
    if (root / "meta" / "info.json").exists():
        return root
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
    from lerobot_juicer.envs.robot_catalog import get_robot
    from lerobot_juicer.testing.doubles import HoldPoseFactory

    env = JuicerAssemblyEnvConfig(
        task=args.task,
        robot=args.robot,
        obs_type=obs_type,
        observation_height=args.image_size,
        observation_width=args.image_size,
    )
    dataset = DatasetConfig(repo_id=f"bench/{root.name}", root=root, num_episodes=args.episodes)
    robot = get_robot(args.robot)
    generate(
        GenerationConfig(dataset=dataset, keep_failures=True, max_attempts=1),
        env.generation_kwargs(),
        env.dataset_features(),
        env.fps,
        robot.lerobot_robot_type or robot.name,
        ExpertProducer(HoldPoseFactory(args.frames_per_episode)),
        "bench_train",
    )
    return root


def resolve_config(name_or_path: str) -> Path:
    """A JSON file as given, else the shipped config of that name; one line naming the choices if neither."""
    from lerobot_juicer.configs import config_path
    from lerobot_juicer.errors import UserError

    if Path(name_or_path).is_file():
        return Path(name_or_path)
    try:
        return config_path(name_or_path)
    except UserError as e:
        raise SystemExit(f"--config: no such file, and {e}") from e


def parse_train_config(argv: list[str]):
    """The TrainPipelineConfig lerobot-train builds from `argv` (its parser, then its validate())."""
    from lerobot.configs import parser
    from lerobot.configs.train import TrainPipelineConfig

    # wrap() picks the config class from this annotation, so it must be the class itself, not a string
    # (no `from __future__ import annotations` in this file).
    @parser.wrap()
    def parse(cfg: TrainPipelineConfig) -> TrainPipelineConfig:
        return cfg

    saved, sys.argv = sys.argv, ["lerobot-train", *argv]
    try:
        cfg = parse()
    finally:
        sys.argv = saved
    cfg.validate()
    return cfg


class Subject:
    """One configuration built as lerobot-train builds it, with one DataLoader per worker count."""

    def __init__(self, name: str, cfg, accelerator):
        from lerobot.datasets.factory import make_train_eval_datasets
        from lerobot.optim.factory import make_optimizer_and_scheduler
        from lerobot.policies import make_policy, make_pre_post_processors

        self.name, self.cfg, self.accelerator = name, cfg, accelerator
        self.dataset, _ = make_train_eval_datasets(cfg)
        policy = make_policy(cfg=cfg.policy, ds_meta=self.dataset.meta, rename_map=cfg.rename_map)
        self.preprocessor, _ = make_pre_post_processors(
            policy_cfg=cfg.policy, pretrained_path=None, dataset_stats=self.dataset.meta.stats
        )
        optimizer, scheduler = make_optimizer_and_scheduler(cfg, policy)
        self.policy, self.optimizer, self.scheduler = accelerator.prepare(policy, optimizer, scheduler)
        self.loaders = {n: accelerator.prepare(self._dataloader(n)) for n in WORKERS}
        self.tracker = self._tracker()
        self.times: dict[str, list[float]] = {}

    def _dataloader(self, num_workers: int):
        """lerobot-train's DataLoader for a map-style dataset, with `num_workers` workers."""
        import torch
        from lerobot.datasets import EpisodeAwareSampler
        from lerobot.scripts.lerobot_train import _dataloader_worker_kwargs
        from lerobot.utils.collate import lerobot_collate_fn

        cfg, dataset = copy.copy(self.cfg), self.dataset
        cfg.num_workers = num_workers
        sampler = EpisodeAwareSampler(
            dataset.meta.episodes["dataset_from_index"],
            dataset.meta.episodes["dataset_to_index"],
            episode_indices_to_use=dataset.episodes,
            drop_n_last_frames=getattr(cfg.policy, "drop_n_last_frames", 0),
            shuffle=True,
            seed=cfg.seed if cfg.seed is not None else 0,
            absolute_to_relative_idx=dataset.absolute_to_relative_idx,
        )
        return torch.utils.data.DataLoader(
            dataset,
            num_workers=num_workers,
            batch_size=cfg.batch_size,
            shuffle=False,
            sampler=sampler,
            pin_memory=self.accelerator.device.type == "cuda",
            drop_last=False,
            collate_fn=lerobot_collate_fn if dataset.meta.has_language_columns else None,
            **_dataloader_worker_kwargs(cfg),
        )

    def _tracker(self):
        from lerobot.utils.logging_utils import AverageMeter, MetricsTracker

        meters = {
            "loss": AverageMeter("loss", ":.3f"),
            "grad_norm": AverageMeter("grdn", ":.3f"),
            "lr": AverageMeter("lr", ":0.1e"),
            "update_s": AverageMeter("updt_s", ":.3f"),
        }
        return MetricsTracker(
            self.cfg.batch_size,
            self.dataset.num_frames,
            self.dataset.num_episodes,
            meters,
            accelerator=self.accelerator,
        )

    def warmup(self, num_workers: int, warmup: int) -> int:
        """Untimed batches on a fresh iterator: at least the batches its workers fetch ahead, so that the
        timing starts from the loader's steady state, not from a full prefetch queue."""
        return max(warmup, num_workers * (self.cfg.prefetch_factor or 0))

    def record(self, key: str, seconds: float) -> None:
        self.times.setdefault(key, []).append(seconds)

    def train_steps(self, num_workers: int, steps: int, warmup: int) -> None:
        """lerobot-train's loop body: next batch, uint8 cameras to float, preprocessor, update_policy."""
        import torch
        from lerobot.scripts.lerobot_train import update_policy
        from lerobot.utils.utils import cycle

        batches = cycle(self.loaders[num_workers])
        warmup = self.warmup(num_workers, warmup)
        load = prep = update = 0.0
        start = None
        for step in range(warmup + steps):
            if step == warmup:
                load = prep = update = 0.0
                start = time.perf_counter()
            t0 = time.perf_counter()
            batch = next(batches)
            t1 = time.perf_counter()
            for key in self.dataset.meta.camera_keys:
                if key in batch and batch[key].dtype == torch.uint8:
                    batch[key] = batch[key].to(dtype=torch.float32) / 255.0
            batch = self.preprocessor(batch)
            t2 = time.perf_counter()
            update_policy(
                self.tracker,
                self.policy,
                batch,
                self.optimizer,
                self.cfg.optimizer.grad_clip_norm,
                accelerator=self.accelerator,
                lr_scheduler=self.scheduler,
            )
            load, prep, update = load + t1 - t0, prep + t2 - t1, update + time.perf_counter() - t2
        self.record(f"step_w{num_workers}", (time.perf_counter() - start) / steps)
        if num_workers == 0:
            self.record("load_per_sample", load / (steps * self.cfg.batch_size))
            self.record("preprocess", prep / steps)
            self.record("update", update / steps)

    def loader_only(self, num_workers: int, batches: int, warmup: int) -> None:
        """Samples per second the DataLoader delivers when nothing else runs in the training process."""
        from lerobot.utils.utils import cycle

        stream = cycle(self.loaders[num_workers])
        for _ in range(self.warmup(num_workers, warmup)):
            next(stream)
        samples, start = 0, time.perf_counter()
        for _ in range(batches):
            samples += len(next(stream)["index"])
        self.record(f"loader_w{num_workers}", samples / (time.perf_counter() - start))

    def median(self, key: str) -> float:
        return statistics.median(self.times[key])


def build_subjects(args, work: Path) -> list[Subject]:
    from accelerate import Accelerator
    from lerobot.utils.import_utils import register_third_party_plugins

    from lerobot_juicer.testing.random_clip import save_random_clip

    register_third_party_plugins()  # as lerobot-train's main(): registers juicer_dp
    clip = work / "random-clip-text-b32"
    if not (clip / "config.json").exists():
        save_random_clip(clip)
    accelerator = Accelerator(step_scheduler_with_optimizer=False, cpu=args.device == "cpu")
    subjects = []
    for name, (dataset_name, flags) in CONFIGS.items():
        root = record_dataset(work / dataset_name, DATASETS[dataset_name], args)
        argv = [
            f"--config_path={args.config}",
            f"--dataset.repo_id=bench/{dataset_name}",
            f"--dataset.root={root}",
            f"--policy.text_encoder={clip}",
            f"--policy.device={args.device}",
            f"--output_dir={work / 'unused-output' / dataset_name}",
            *([f"--batch_size={args.batch_size}"] if args.batch_size else []),
            *flags,
        ]
        subjects.append(Subject(name, parse_train_config(argv), accelerator))
    return subjects


def measure(subjects: list[Subject], args) -> None:
    for round_index in range(args.rounds):
        for subject in subjects:
            for num_workers in WORKERS:
                subject.train_steps(num_workers, args.steps, args.warmup)
            for num_workers in WORKERS:
                subject.loader_only(num_workers, args.steps, args.warmup)
        print(f"  round {round_index + 1}/{args.rounds} done", flush=True)


def report(subjects: list[Subject], args) -> None:
    import torch

    batch = subjects[0].cfg.batch_size
    print(
        f"\njuicer_dp training, {args.task} on {args.robot}, batch {batch}, device {args.device}, torch "
        f"{torch.get_num_threads()} threads; median of {args.rounds} rounds of {args.steps} steps"
    )
    for subject in subjects:
        ds, config = subject.dataset, subject.cfg.policy
        images = f", resize {config.resize_shape}, crop {config.crop_ratio}" if config.image_features else ""
        print(
            f"  {subject.name}: {ds.num_episodes} episodes, {ds.num_frames} frames, dataset cameras "
            f"{len(ds.meta.camera_keys)}; policy inputs {sorted(config.input_features)}{images}"
        )
    rows = [
        ("loader, num_workers=0 (ms per sample)", lambda s: f"{s.median('load_per_sample') * 1e3:.2f}"),
        ("  = per step (s)", lambda s: f"{s.median('load_per_sample') * batch:.3f}"),
        ("preprocessor (s per step)", lambda s: f"{s.median('preprocess'):.3f}"),
        ("update: forward+backward+optimizer (s)", lambda s: f"{s.median('update'):.3f}"),
        ("training step, num_workers=0 (s)", lambda s: f"{s.median('step_w0'):.3f}"),
        ("training step, num_workers=2 (s)", lambda s: _against(s, "step_w2", "step_w0", "{:.3f}")),
        ("loader alone, num_workers=0 (samples/s)", lambda s: f"{s.median('loader_w0'):.0f}"),
        (
            "loader alone, num_workers=2 (samples/s)",
            lambda s: _against(s, "loader_w2", "loader_w0", "{:.0f}"),
        ),
    ]
    header = f"{'':42}" + "".join(f" | {s.name:>26}" for s in subjects)
    print(header)
    print("-" * len(header))
    for label, cell in rows:
        print(f"{label:42}" + "".join(f" | {cell(s):>26}" for s in subjects))
    print("(x 0 workers: the figure with 2 workers over the same figure with 0, measured in the same rounds)")


def _against(subject: Subject, key: str, reference: str, fmt: str) -> str:
    value = subject.median(key)
    return f"{fmt.format(value)} ({value / subject.median(reference):.2f}x 0 workers)"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--config", default="juicer_dp_cpu", help="a shipped config's name (juicer-config) or a JSON file"
    )
    parser.add_argument("--task", default="peg_in_hole")
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--episodes", type=int, default=8, help="episodes per recorded dataset")
    parser.add_argument("--frames_per_episode", type=int, default=200, help="expert steps (+5 settle frames)")
    parser.add_argument("--image_size", type=int, default=224, help="recorded camera size (square)")
    parser.add_argument("--batch_size", type=int, default=None, help="default: the config's")
    parser.add_argument("--steps", type=int, default=10, help="timed steps (or batches) per measurement")
    parser.add_argument("--warmup", type=int, default=1, help="untimed steps on each fresh iterator")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--device", default="cpu", help="--policy.device (cpu or cuda)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument(
        "--work_dir",
        type=Path,
        default=None,
        help="keep the datasets here; ones already there are reused as they are (default: temp)",
    )
    args = parser.parse_args()
    args.config = resolve_config(args.config)

    import logging

    logging.getLogger().setLevel(logging.WARNING)
    from transformers.utils import logging as transformers_logging

    transformers_logging.set_verbosity_error()
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work_dir or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        subjects = build_subjects(args, work)
        for subject in subjects:
            per_epoch = len(subject.loaders[0])  # batches: sampled frames (drop_n_last_frames) / batch
            needed = subject.warmup(max(WORKERS), args.warmup) + args.steps
            if needed > per_epoch:
                print(
                    f"note: {subject.name}: {needed} batches per measurement but "
                    f"{per_epoch} per epoch; epoch restarts fall inside the timing (record more frames)"
                )
        load_before = os.getloadavg()[0]
        measure(subjects, args)
        load_after = os.getloadavg()[0]
        print(f"load average (1 min) before/after timing: {load_before:.2f} / {load_after:.2f}")
        report(subjects, args)


if (
    __name__ == "__main__"
):  # the runner's writer and the loader's workers are spawned: they re-import this file
    main()
