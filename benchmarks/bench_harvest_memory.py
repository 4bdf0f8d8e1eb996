"""juicer-harvest's peak memory: 8 one_leg rollouts at 224² with two cameras, written as a dataset.

    .venv/bin/python benchmarks/bench_harvest_memory.py                      # the target configuration
    .venv/bin/python benchmarks/bench_harvest_memory.py --episode_seconds 5  # a quicker look

A randomly initialised `juicer_dp` (front and wrist cameras, no language; images resized to 64² inside
the policy, which changes nothing the harvester stores) drives one vector env of `--envs` sub-envs
through LeRobot's rollout for the task's full episode (one_leg: 40 s, 1200 steps); every rollout is
kept (`keep_failures`), so all of them go through the writer too. Peak RSS and PSS are sampled every
0.2 s over this process and all its children (the writer process); the kernel's high-water marks of
this process and of its largest child are printed too. Target (issue 14): <= 3 GB for the whole run.
"""

from __future__ import annotations

import argparse
import logging
import resource
import tempfile
import threading
import time
from pathlib import Path

import psutil

GB = 1024**3


class PeakRss:
    """Samples this process plus its live descendants: `rss` is the largest sum of their RSS seen (pages
    shared between them, such as libraries, counted in each), `pss` the largest sum of their PSS (shared
    pages split between the processes that map them: what the run costs the machine)."""

    def __init__(self, interval_s: float = 0.2):
        self.interval_s, self.rss, self.pss, self._stop = interval_s, 0, 0, threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        me = psutil.Process()
        while not self._stop.is_set():
            rss = pss = 0
            for p in [me, *me.children(recursive=True)]:
                try:
                    info = p.memory_full_info()
                except psutil.Error:
                    continue  # exited between listing and reading
                rss, pss = rss + info.rss, pss + info.pss
            self.rss, self.pss = max(self.rss, rss), max(self.pss, pss)
            time.sleep(self.interval_s)

    def __enter__(self) -> PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def save_random_policy(path: Path, env_cfg) -> None:
    """A randomly initialised small `juicer_dp` for `env_cfg`'s features, saved with its processors."""
    import lerobot_policy_juicer  # noqa: F401  (registers juicer_dp)
    from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
    from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy
    from lerobot_juicer.testing.policies import save_random_policy as save

    save(
        path,
        env_cfg,
        JuicerDPConfig,
        JuicerDPPolicy,
        use_language=False,
        resize_shape=(64, 64),
        horizon=16,
        n_action_steps=8,
        down_dims=(32, 64),
        image_feature_dim=32,
        diffusion_step_embed_dim=32,
        num_inference_steps=2,
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--image_size", type=int, default=224)
    parser.add_argument("--task", default="one_leg")
    parser.add_argument("--episode_seconds", type=float, default=None, help="default: the task's")
    parser.add_argument("--vcodec", default=None, help="camera codec (default: LeRobot's, AV1)")
    args = parser.parse_args()

    logging.basicConfig(level=logging.WARNING)
    from lerobot.configs.video import RGBEncoderConfig, rgb_encoder_defaults

    from lerobot_juicer.datagen.dataset.config import DatasetConfig
    from lerobot_juicer.datagen.harvest.harvest import HarvestConfig, PolicyRef, run
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(
        task=args.task,
        obs_type="pixels_agent_pos",
        observation_height=args.image_size,
        observation_width=args.image_size,
        episode_seconds=args.episode_seconds,
    )
    encoder = RGBEncoderConfig(vcodec=args.vcodec) if args.vcodec else rgb_encoder_defaults()
    with tempfile.TemporaryDirectory() as tmp:
        policy = Path(tmp) / "policy"
        save_random_policy(policy, env_cfg)
        cfg = HarvestConfig(
            policy=PolicyRef(str(policy)),
            env=env_cfg,
            dataset=DatasetConfig(
                repo_id="local/bench_harvest",
                root=Path(tmp) / "rollouts",
                num_episodes=args.envs,
                rgb_encoder=encoder,
            ),
            batch_size=args.envs,
            keep_failures=True,
        )
        start = time.perf_counter()
        with PeakRss() as peak:
            report = run(cfg)
        seconds = time.perf_counter() - start
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    print(
        f"{args.envs} {args.task} rollouts, {args.image_size}² x 2 cameras, {env_cfg.max_episode_steps} steps "
        f"each: {report.episodes_written} episodes, {report.frames} frames written in {seconds:.0f} s"
    )
    print(f"peak RSS, this process + children (sampled): {peak.rss / GB:.2f} GB  (target <= 3 GB)")
    print(f"peak PSS, this process + children (sampled): {peak.pss / GB:.2f} GB")
    print(f"peak RSS, this process alone: {own / GB:.2f} GB; largest child (the writer): {child / GB:.2f} GB")


if __name__ == "__main__":
    main()
