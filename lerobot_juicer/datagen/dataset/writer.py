"""Episodes → a standard LeRobotDataset v3, crash-safe and resumable.

Layout while generating (`<root>.work/` beside the final dataset):
    parts/ep-000012/   one finalized single-episode LeRobotDataset per completed episode, plus part.json
    tmp/…              an episode being written; whatever is here at start-up was interrupted and is deleted
    dataset/           every part merged in episode-index order with `aggregate_datasets`: the finished
                       dataset, renamed to the root only once it is complete
    fingerprint.json   what the episodes depend on (config, env, features, code); `--resume` checks it
    LOCK               held by the run in progress, with its pid
A part is renamed into `parts/` only after `finalize()`, so a SIGKILL at any moment loses at most the
episode in flight and never corrupts a completed one. The final dataset's episode i is part i whichever
worker wrote it, and it is byte-for-byte what stock LeRobot's `aggregate_datasets` writes.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from lerobot.configs.video import RGBEncoderConfig, rgb_encoder_defaults

from lerobot_juicer.datagen.dataset.fingerprint import (
    FINGERPRINT_FILE,
    canonical,
    describe,
    fingerprint_differences,
)
from lerobot_juicer.datagen.dataset.lock import LOCK_FILE, folder_lock
from lerobot_juicer.datagen.recording.episode import Episode
from lerobot_juicer.errors import UserError

logger = logging.getLogger(__name__)

PART_META = "part.json"
# Frames a camera's streaming encoder may hold queued before the next frame is added.
ENCODER_BACKLOG = 16


class FingerprintMismatchError(UserError):
    """`--resume` was asked to continue a work folder started with another config."""


class DestinationTakenError(UserError, FileExistsError):
    """The dataset, or an interrupted run's episodes, are where a run without the right flag would write."""


def provenance_features(state_size: int, extra: dict[str, dict] | None = None) -> dict[str, dict]:
    """Columns outside `observation.*`, which LeRobot's training batches drop (policies never see them)."""
    return {
        "source": {"dtype": "string", "shape": (1,), "names": None},
        "source_episode": {"dtype": "int64", "shape": (1,), "names": None},  # -1: not derived from another
        "source_frame": {"dtype": "int64", "shape": (1,), "names": None},
        "sim_state": {"dtype": "float64", "shape": (state_size,), "names": None},
        **(extra or {}),
    }


@dataclass(frozen=True)
class DatasetSpec:
    """Everything needed to create a part: the same for every part of one dataset."""

    repo_id: str
    fps: int
    features: dict[str, dict]
    robot_type: str
    use_videos: bool = True
    # Frames go straight to the video encoders (LeRobot's streaming encoder) instead of through PNG files
    # re-read at `save_episode`: the writer's cost per episode drops by more than half (bench_writer.py).
    streaming_encoding: bool = True
    # Threads per video encoder; 1 keeps each worker process on its own core, so workers scale.
    encoder_threads: int | None = 1
    # LeRobot's camera encoder settings (codec, quality, preset); its defaults: AV1, the Hub's format.
    rgb_encoder: RGBEncoderConfig = field(default_factory=rgb_encoder_defaults)


def episode_to_frames(episode: Episode, features: dict[str, dict]) -> Iterator[dict[str, Any]]:
    """LeRobot `add_frame` dicts for an episode, with provenance, one at a time: a camera image may be
    anything `np.asarray` reads (a rollout's are read from disk here), so only the frame being added
    is in memory."""
    for f in episode.frames:
        obs = f.observation
        row: dict[str, Any] = {
            "observation.state": np.asarray(obs["agent_pos"], np.float32),
            "action": np.asarray(f.action, np.float32),
            "task": f.task,
            "source": str(episode.source),
            "source_episode": np.array([episode.metadata.get("source_episode", -1)], np.int64),
            "source_frame": np.array([f.extras.get("source_frame", -1)], np.int64),
            "sim_state": np.asarray(f.sim_state, np.float64),
        }
        for cam, image in obs.get("pixels", {}).items():
            row[f"observation.images.{cam}"] = np.asarray(image)
        if "observation.environment_state" in features:
            row["observation.environment_state"] = np.asarray(obs["environment_state"], np.float32)
        for key, value in f.extras.items():
            if key in features and key not in row and key != "source_frame":
                row[key] = np.atleast_1d(np.asarray(value, dtype=features[key]["dtype"]))
        yield row


class WorkDir:
    """The `<root>.work` folder: its lock and fingerprint, completed parts, interrupted remains, and the
    finished dataset before it replaces whatever is at `root`."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.path = self.root.with_name(self.root.name + ".work")
        self.parts = self.path / "parts"
        self.tmp = self.path / "tmp"
        self.staged = self.path / "dataset"
        self.fingerprint_file = self.path / FINGERPRINT_FILE
        # The dataset an `--overwrite` run replaces, during the two renames of `install` only.
        self.replaced = self.root.with_name(self.root.name + ".replaced")

    def locked(self) -> contextlib.AbstractContextManager:
        """Hold the work folder's lock: a second run on the same root is refused while this one lives."""
        return folder_lock(self.path, "pass another --dataset.root")

    def prepare(self, resume: bool, overwrite: bool, fingerprint: dict | None = None) -> None:
        """Check the destination before any work is done, and clean up after an interruption.

        Call with the lock held. An existing dataset at `root` is only replaced by `install`, once the
        new one is complete. `fingerprint` (the runner's, `fingerprint.run_fingerprint`) is written into
        a new work folder and must equal the one a resumed work folder holds.
        """
        self._finish_interrupted_install()
        if self.root.exists() and not overwrite:
            raise DestinationTakenError(
                f"dataset folder {self.root} already exists; pass --overwrite=true to replace it"
            )
        has_parts = any(self.parts.glob("ep-*"))
        if resume and fingerprint is not None and (has_parts or self.fingerprint_file.exists()):
            resume = self._check_fingerprint(fingerprint, overwrite)
        if not resume:
            if not overwrite and has_parts:
                raise DestinationTakenError(
                    f"{self.path} holds episodes of an interrupted run; pass --resume=true to continue it or "
                    "--overwrite=true to start over"
                )
            self._clear()
        self.parts.mkdir(parents=True, exist_ok=True)
        # Half-written episodes, and what is rebuilt from the parts (the source of truth).
        for leftover in (self.tmp, self.staged):
            if leftover.exists():
                shutil.rmtree(leftover)
        self.tmp.mkdir(parents=True)
        try:
            if fingerprint is not None and not self.fingerprint_file.exists():
                self.fingerprint_file.write_text(json.dumps(fingerprint, indent=1, sort_keys=True))
            probe = self.path / ".write-test"
            probe.write_text("ok")
            probe.unlink()
        except OSError as e:
            raise PermissionError(f"cannot write under {self.path}: {e}") from e

    def _clear(self) -> None:
        """Empty the work folder, all but its lock."""
        for entry in self.path.iterdir() if self.path.exists() else ():
            if entry.name == LOCK_FILE:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()

    def _check_fingerprint(self, fingerprint: dict, overwrite: bool) -> bool:
        """Whether the work folder can be resumed: its fingerprint equals `fingerprint`. Otherwise it is
        refused, or, with `overwrite`, to be discarded (False)."""
        try:
            recorded = json.loads(self.fingerprint_file.read_text())
            differences = fingerprint_differences(recorded, canonical(fingerprint))
        except (OSError, ValueError):
            differences = ["fingerprint (missing or unreadable)"]
        if not differences:
            return True
        if overwrite:
            logger.warning(
                "discarding %s: started with a different config (%s)", self.path, describe(differences)
            )
            return False
        raise FingerprintMismatchError(
            f"cannot resume {self.path}: it was started with a different config (differs: "
            f"{describe(differences)}); pass --resume=false with another --dataset.root to keep it, "
            "or --overwrite=true to discard it and start over"
        )

    def install(self, dataset: Path) -> None:
        """Make the finished `dataset` the one at `root`: the old one is renamed aside, the new one renamed
        in, then the old one deleted. Both renames stay on one file system, so each is atomic and a crash
        between them leaves the old dataset at `replaced`, where `prepare` puts it back."""
        if self.replaced.exists():
            shutil.rmtree(self.replaced)  # an earlier install crashed after the new dataset was in place
        if self.root.exists():
            os.replace(self.root, self.replaced)
        os.replace(dataset, self.root)
        shutil.rmtree(self.replaced, ignore_errors=True)

    def _finish_interrupted_install(self) -> None:
        if not self.replaced.exists():
            return
        if self.root.exists():
            shutil.rmtree(self.replaced)  # the new dataset was in place: only the deletion was left
        else:
            os.replace(self.replaced, self.root)
            logger.warning(
                "%s was being replaced when a run stopped; the previous dataset is back", self.root
            )

    def part_dir(self, episode_index: int) -> Path:
        return self.parts / f"ep-{episode_index:06d}"

    def completed(self) -> dict[int, dict]:
        """Episode index → part metadata, for every part that was finalized."""
        done = {}
        for meta in sorted(self.parts.glob(f"ep-*/{PART_META}")):
            done[int(meta.parent.name.split("-")[1])] = json.loads(meta.read_text())
        return done


def quiet_encoders() -> None:
    """Keep the terminal for the generator's own progress bar.

    Per episode, SVT-AV1 prints a dozen-line banner for each camera and `datasets` a progress bar for a
    step of LeRobot's `save_episode`; neither says anything a user can act on. Errors still come
    through. Called before every part. `datasets`' bars are off for good where `lerobot_juicer.datagen`
    was imported before `datasets` (the generator commands); this covers a process that imported it first.
    """
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 reads it as each encoder starts: errors only
    import datasets

    datasets.disable_progress_bars()
    # Not `av.logging.set_level`: it routes every FFmpeg message through a Python callback that takes the
    # GIL from the encoder threads, and LeRobot restores FFmpeg's own logging around its video calls.


def write_part(spec: DatasetSpec, work: WorkDir, episode_index: int, episode: Episode, meta: dict) -> Path:
    """Write one episode as a finalized single-episode dataset, then move it into place atomically."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    quiet_encoders()
    tmp = work.tmp / f"ep-{episode_index:06d}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    dataset = LeRobotDataset.create(
        spec.repo_id,
        fps=spec.fps,
        features=spec.features,
        root=tmp,
        robot_type=spec.robot_type,
        use_videos=spec.use_videos,
        streaming_encoding=spec.streaming_encoding,
        encoder_threads=spec.encoder_threads,
        rgb_encoder=spec.rgb_encoder,
        # The streaming encoder drops frames when its queue is full (right for live cameras, wrong here):
        # a queue that holds the whole episode never fills, so every frame is encoded.
        encoder_queue_maxsize=len(episode.frames) + 1,
    )
    for row in episode_to_frames(episode, spec.features):
        _wait_for_encoders(dataset, ENCODER_BACKLOG)
        dataset.add_frame(row)
    # Workers are the parallelism; LeRobot's own encoder pool would fork from (daemonic) workers.
    dataset.save_episode(parallel_encoding=False)
    dataset.finalize()
    (tmp / PART_META).write_text(json.dumps(meta, indent=1))
    final = work.part_dir(episode_index)
    try:
        os.replace(tmp, final)  # atomic on one file system: the part exists whole or not at all
    except OSError:
        if not (final / PART_META).exists():
            raise
        # Another run of the same (retried) task committed this episode first: the same seeds, so the
        # same episode; the first part stays.
        shutil.rmtree(tmp)
    return final


def _wait_for_encoders(dataset, backlog: int) -> None:
    """Return once no live camera encoder has `backlog` frames queued. Frames are added much faster
    than they are encoded and each queued frame is a copy: without this wait a whole episode would be
    copied into the queues. LeRobot exposes no queue size, so this reads its streaming encoder's
    private queues, and does not wait where they are not found (a dead encoder is `add_frame`'s error)."""
    encoder = getattr(getattr(dataset, "writer", None), "_streaming_encoder", None)
    queues = getattr(encoder, "_frame_queues", None) or {}
    threads = getattr(encoder, "_threads", None) or {}

    def backlogged(key) -> bool:
        return queues[key].qsize() >= backlog and key in threads and threads[key].is_alive()

    while any(backlogged(key) for key in list(queues)):
        time.sleep(0.002)


def merge(repo_id: str, sources: list[Path], destination: Path) -> None:
    """Merge finalized datasets in the given order with LeRobot's `aggregate_datasets`."""
    from lerobot.datasets.aggregate import aggregate_datasets

    if not sources:
        raise ValueError("nothing to merge: no completed episodes")
    if len(sources) == 1:
        shutil.copytree(sources[0], destination)
        (destination / PART_META).unlink(missing_ok=True)
        return
    with contextlib.redirect_stderr(io.StringIO()):  # its per-step bars would garble the generator's
        aggregate_datasets(
            repo_ids=[repo_id] * len(sources),
            aggr_repo_id=repo_id,
            roots=list(sources),
            aggr_root=destination,
        )
