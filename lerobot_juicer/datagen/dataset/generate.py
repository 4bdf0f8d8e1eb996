"""One runner for every generator: seeding, retries, its backends (local worker processes or Ray tasks),
progress, resumption, the merge into one LeRobotDataset, the dataset card and the Hub push.

A generator only supplies an `EpisodeProducer` — a picklable callable `(env, seed) -> Episode` — and
its name; `juicer-demos`, `juicer-augment` and `juicer-harvest` differ in nothing else. A generator
that adds to the finished dataset (`juicer-explore`'s sub-task labels) passes a `Finisher`.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from lerobot_juicer.datagen.dataset.card import write_card
from lerobot_juicer.datagen.dataset.config import GenerationConfig, GenerationReport
from lerobot_juicer.datagen.dataset.env_sidecar import write_env_config
from lerobot_juicer.datagen.dataset.fingerprint import run_fingerprint
from lerobot_juicer.datagen.dataset.hub import push_dataset
from lerobot_juicer.datagen.dataset.jobs import EpisodeJob, failed_indices
from lerobot_juicer.datagen.dataset.writer import (
    DatasetSpec,
    WorkDir,
    merge,
    provenance_features,
)
from lerobot_juicer.datagen.recording.episode import EpisodeProducer

logger = logging.getLogger(__name__)

# Called on the merged dataset before it is installed, with the kept episodes' part metadata in episode
# order (the producer's `Episode.metadata` among it); may rewrite the dataset's files and returns rows
# for the card's table.
Finisher = Callable[[Path, list[dict]], dict[str, Any]]


def _run_processes(gen: GenerationConfig, job: EpisodeJob, work: WorkDir, progress: _Progress) -> None:
    from lerobot_juicer.datagen.dataset import process_backend

    process_backend.run(gen, job, work, progress)


def _run_ray(gen: GenerationConfig, job: EpisodeJob, work: WorkDir, progress: _Progress) -> None:
    from lerobot_juicer.datagen.dataset import ray_backend

    ray_backend.run(gen, job, work, progress)


def _check_ray(gen: GenerationConfig) -> None:
    from lerobot_juicer.datagen.dataset.ray_cluster import check_reachable

    check_reachable(gen.ray.address)


@dataclass(frozen=True)
class Backend:
    """Who runs a job's episodes. `run(gen, job, work, progress)` records every index of `job` as its
    own part under `work` and feeds each outcome to `progress.consume`; `check(gen)` fails in one line,
    before the work folder or the progress bar exist, when the backend cannot start. Every backend runs
    the same `generate_episodes` loop, so the seeds, the parts and the merge are the same whichever runs."""

    run: Callable[[GenerationConfig, EpisodeJob, WorkDir, _Progress], None]
    check: Callable[[GenerationConfig], None] = lambda gen: None


BACKENDS: dict[str, Backend] = {"processes": Backend(_run_processes), "ray": Backend(_run_ray, _check_ray)}


def backend_name(gen: GenerationConfig) -> str:
    """`ray` when `--ray.address` is given, else `processes` (`--num_workers` on this machine)."""
    return "ray" if gen.ray.address else "processes"


def generate(
    gen: GenerationConfig,
    env_kwargs: dict,
    features: dict[str, dict],
    fps: int,
    robot_type: str,
    producer: EpisodeProducer,
    generator: str,
    card_details: dict[str, Any] | None = None,
    state_size: int | None = None,
    finish: Finisher | None = None,
) -> GenerationReport:
    """Run `producer` for `gen.dataset.num_episodes` episodes; leave one merged dataset at `gen.dataset.local_root()`.

    One run per root at a time (the work folder's lock). An existing dataset there is replaced only
    once the new one is complete; `--resume` continues only a work folder with this run's fingerprint.
    """
    backend = BACKENDS[backend_name(gen)]
    backend.check(gen)
    work = WorkDir(gen.dataset.local_root())
    with work.locked():
        fingerprint = run_fingerprint(gen, env_kwargs, features, generator)
        work.prepare(resume=gen.resume, overwrite=gen.overwrite, fingerprint=fingerprint)
        spec = _dataset_spec(gen, env_kwargs, features, fps, robot_type, state_size)
        done = work.completed()
        failed = failed_indices(work) if gen.resume else set()
        todo = [i for i in range(gen.dataset.num_episodes) if i not in done and i not in failed]
        if done:
            logger.info("resuming: %d completed episodes kept, %d to go", len(done), len(todo))
        job = EpisodeJob(
            0,
            todo,
            env_kwargs,
            producer,
            spec,
            work.root,
            gen.seed,
            gen.max_attempts,
            gen.keep_failures,
        )
        progress = _Progress(generator, len(todo), done, len(failed))
        if todo:
            backend.run(gen, job, work, progress)
        progress.close()
        report = progress.report(work.root, episodes_written=len(work.completed()))
        if not report.episodes_written:
            logger.error(
                "no episode was kept (%d attempts; reasons: %s); nothing written to %s",
                report.attempts,
                report.failure_reasons or "none recorded",
                work.root,
            )
            shutil.rmtree(work.path)
            return report
        card_config = {
            "generation": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(gen).items()},
            "env": env_kwargs,
            **(card_details or {}),
        }
        card = _install(gen, work, env_kwargs, generator, report, card_config, finish)
    if gen.dataset.push_to_hub:
        report.pushed = push_dataset(work.root, gen.dataset.repo_id, private=gen.dataset.private, card=card)
    logger.info(
        "wrote %d episodes (%d frames) to %s; success %.0f%% over %d attempts, %.0f frames/s",
        report.episodes_written,
        _count_frames(work.root),
        work.root,
        100 * report.success_rate,
        report.attempts,
        report.frames_per_s,
    )
    return report


def generate_for_env(
    gen: GenerationConfig,
    env_cfg,
    producer: EpisodeProducer,
    generator: str,
    card_details: dict[str, Any] | None = None,
    finish: Finisher | None = None,
) -> GenerationReport:
    """`generate` for episodes of the env a `JuicerEnvConfig` describes (its first task): its generation
    kwargs, its dataset features (the real follower's schema), its fps and the follower's robot type."""
    from lerobot_juicer.envs.robot_catalog import get_robot

    robot = get_robot(env_cfg.robot)
    robot_type = robot.lerobot_robot_type or robot.name
    features = env_cfg.dataset_features()
    return generate(
        gen,
        env_cfg.generation_kwargs(),
        features,
        env_cfg.fps,
        robot_type,
        producer,
        generator,
        card_details,
        finish=finish,
    )


def _dataset_spec(
    gen: GenerationConfig,
    env_kwargs: dict,
    features: dict[str, dict],
    fps: int,
    robot_type: str,
    state_size: int | None,
) -> DatasetSpec:
    """The schema every part is written with: the generator's features plus the provenance columns."""
    if state_size is None:
        from lerobot_juicer.envs.env import JuicerEnv

        state_size = JuicerEnv(**{**env_kwargs, "obs_type": "state"}).state_size
    return DatasetSpec(
        gen.dataset.repo_id,
        fps,
        {**features, **provenance_features(state_size)},
        robot_type,
        rgb_encoder=gen.dataset.rgb_encoder,
    )


class _Progress:
    """This run's counts, on top of a resumed run's completed episodes, and the progress bar."""

    def __init__(self, generator: str, todo: int, done: dict[int, dict], failed: int):
        attempts, successes = (
            sum(m["attempts"] for m in done.values()),
            sum(m["success"] for m in done.values()),
        )
        self.totals = GenerationReport(
            root=Path(), episodes_failed=failed, attempts=attempts, successes=successes
        )
        # Node and step retries of the kept episodes whose producer reports them (metadata "retries").
        self.retries, self.reporting = 0, 0
        self.start = time.perf_counter()
        self.bar = tqdm(total=todo, desc=generator, unit="ep")

    def consume(self, kind: str, meta: dict) -> None:
        if kind == "worker_done":
            return
        t = self.totals
        t.attempts += meta["attempts"]
        t.successes += int(meta.get("success", False))
        t.frames += meta.get("frames", 0)
        t.episodes_failed += kind == "failed"
        for r in meta.get("reasons", []):
            t.failure_reasons[r] = t.failure_reasons.get(r, 0) + 1
        if isinstance(meta.get("retries"), int):
            self.retries += meta["retries"]
            self.reporting += 1
        self.bar.update(1)
        self.bar.set_postfix(self.postfix())

    def postfix(self) -> dict[str, str]:
        """The bar's fields: success rate, retries per kept episode (where reported), frames per second."""
        t = self.totals
        fields = {"success": f"{t.success_rate:.0%}"}
        if self.reporting:
            fields["retries"] = f"{self.retries / self.reporting:.1f}/ep"
        fields["fps"] = f"{t.frames / (time.perf_counter() - self.start):.0f}"
        return fields

    def close(self) -> None:
        self.bar.close()
        self.totals.seconds = time.perf_counter() - self.start

    def report(self, root: Path, episodes_written: int) -> GenerationReport:
        return replace(self.totals, root=root, episodes_written=episodes_written)


def _install(
    gen: GenerationConfig,
    work: WorkDir,
    env_kwargs: dict,
    generator: str,
    report: GenerationReport,
    card_config: dict,
    finish: Finisher | None = None,
) -> str:
    """Merge the parts into the finished dataset and put it at the root; returns its card."""
    # Episode i of the dataset is the one generated for index i, whichever worker made it and whether
    # or not a resumed run did: parts are merged in index order, in one pass, into the work folder's
    # staged dataset, which replaces the root only once it is complete.
    done = work.completed()
    merge(gen.dataset.repo_id, [work.part_dir(index) for index in sorted(done)], work.staged)
    write_env_config(work.staged, env_kwargs, generator)
    rows = finish(work.staged, [done[index] for index in sorted(done)]) if finish else None
    card = write_card(work.staged, generator=generator, report=report, config=card_config, rows=rows)
    work.install(work.staged)  # the old dataset, if any, is replaced only now that the new one is whole
    shutil.rmtree(work.path)
    return card


def _count_frames(root: Path) -> int:
    info = json.loads((root / "meta" / "info.json").read_text())
    return int(info["total_frames"])
