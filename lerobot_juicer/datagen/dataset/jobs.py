"""One batch of episodes and the loop that records them, whichever backend runs it.

An `EpisodeJob` names episode indices; episode `i` is tried with the seeds `base_seed + i`,
`base_seed + i + SEED_STRIDE`, … whoever runs it, so the dataset depends on the seed alone, not on
the backend, the worker or the order in which jobs finish. Each kept episode becomes its own part
through a writer (`PartWriter`, a process beside a worker, or `InlineWriter`, in the same process),
and every outcome is reported as an event `(kind, index, meta)`: "episode" once its part is
committed, "failed" once its attempts are spent.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lerobot_juicer.datagen.dataset.config import SEED_STRIDE
from lerobot_juicer.datagen.dataset.writer import DatasetSpec, WorkDir, write_part
from lerobot_juicer.datagen.recording.episode import Episode, PlanningFailed

FAILED_FOLDER = "failed"


@dataclass(frozen=True)
class EpisodeJob:
    worker_id: int
    indices: list[int]
    env_kwargs: dict
    producer: Any
    spec: DatasetSpec
    work_root: Path
    base_seed: int
    max_attempts: int
    keep_failures: bool


class EventList(list):
    """Events collected in memory (a queue's `put`), for a backend that returns them with the job."""

    def put(self, event: tuple) -> None:
        self.append(event)


class InlineWriter:
    """Writes each kept episode's part in the calling process, then reports it; `PartWriter`'s interface."""

    def __init__(self, spec: DatasetSpec, work: WorkDir, events):
        self.spec, self.work, self.events = spec, work, events

    def submit(self, index: int, episode: Episode, meta: dict) -> None:
        write_part(self.spec, self.work, index, episode, meta)
        self.events.put(("episode", index, meta))

    def close(self) -> None:
        return None

    def terminate(self) -> None:
        return None


def generate_episodes(job: EpisodeJob, env, work: WorkDir, writer, events) -> None:
    """Record the job's episodes in `env`: each kept one goes to `writer`, each spent one to `events`."""
    for index in job.indices:
        attempts, reasons = 0, []
        for attempt in range(job.max_attempts):
            seed = job.base_seed + index + attempt * SEED_STRIDE
            attempts += 1
            start = time.perf_counter()
            try:
                episode = job.producer(env, seed=seed, index=index)
            except PlanningFailed as e:
                reasons.append(f"planning failed: {e}")
                continue
            elapsed = time.perf_counter() - start
            if not episode.success:
                reasons.append(episode.metadata.get("failure_reason", "not successful"))
            if episode.success or job.keep_failures:
                meta = {
                    "seed": seed,
                    "success": episode.success,
                    "attempts": attempts,
                    "frames": len(episode),
                    "seconds": elapsed,
                    "source": str(episode.source),
                    "worker": job.worker_id,
                    "reasons": reasons,
                    **{k: v for k, v in episode.metadata.items() if _jsonable(v)},
                }
                writer.submit(index, episode, meta)
                break
        else:
            meta = {"attempts": attempts, "reasons": reasons, "worker": job.worker_id}
            (work.path / FAILED_FOLDER).mkdir(exist_ok=True)
            (work.path / FAILED_FOLDER / f"ep-{index:06d}.json").write_text(json.dumps(meta))
            events.put(("failed", index, meta))


def failed_indices(work: WorkDir) -> set[int]:
    """Indices whose attempts were all spent, as recorded in the work folder."""
    return {int(p.stem.split("-")[1]) for p in (work.path / FAILED_FOLDER).glob("ep-*.json")}


def _jsonable(value) -> bool:
    try:
        json.dumps(value)
        return True
    except TypeError:
        return False
