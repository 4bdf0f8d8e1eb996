"""Episodes → a standard LeRobotDataset v3, crash-safe and resumable.

Layout while generating (`<root>.work/` beside the final dataset):
    parts/ep-000012/   one finalized single-episode LeRobotDataset per completed episode, plus part.json
    tmp/…              an episode being written; whatever is here at start-up was interrupted and is deleted
    shards/merged/     every part merged in episode-index order with `aggregate_datasets`, then renamed
                       to the root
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from lerobot.configs.video import RGBEncoderConfig, rgb_encoder_defaults

from lerobot_juicer.datagen.recording.episode import Episode

logger = logging.getLogger(__name__)

PART_META = "part.json"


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


def episode_to_frames(episode: Episode, features: dict[str, dict]) -> list[dict[str, Any]]:
    """LeRobot `add_frame` dicts for an episode, with provenance."""
    frames = []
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
            row[f"observation.images.{cam}"] = image
        if "observation.environment_state" in features:
            row["observation.environment_state"] = np.asarray(obs["environment_state"], np.float32)
        for key, value in f.extras.items():
            if key in features and key not in row and key != "source_frame":
                row[key] = np.atleast_1d(np.asarray(value, dtype=features[key]["dtype"]))
        frames.append(row)
    return frames


class WorkDir:
    """The `<root>.work` folder: completed parts, the interrupted remains, and shards."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.path = self.root.with_name(self.root.name + ".work")
        self.parts = self.path / "parts"
        self.tmp = self.path / "tmp"
        self.shards = self.path / "shards"

    def prepare(self, resume: bool, overwrite: bool) -> None:
        """Check the destination before any work is done, and clean up after an interruption."""
        if self.root.exists():
            if not overwrite:
                raise FileExistsError(
                    f"dataset folder {self.root} already exists; pass --overwrite=true to replace it"
                )
            shutil.rmtree(self.root)
        if self.path.exists() and not resume:
            if not overwrite and any(self.parts.glob("ep-*")):
                raise FileExistsError(
                    f"{self.path} holds episodes of an interrupted run; pass --resume=true to continue it or "
                    "--overwrite=true to start over"
                )
            shutil.rmtree(self.path)
        self.parts.mkdir(parents=True, exist_ok=True)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)  # half-written episodes of a killed run
        self.tmp.mkdir(parents=True)
        if self.shards.exists():
            shutil.rmtree(self.shards)  # rebuilt from parts: parts are the source of truth
        probe = self.path / ".write-test"
        try:
            probe.write_text("ok")
            probe.unlink()
        except OSError as e:
            raise PermissionError(f"cannot write under {self.path}: {e}") from e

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
        dataset.add_frame(row)
    # Workers are the parallelism; LeRobot's own encoder pool would fork from (daemonic) workers.
    dataset.save_episode(parallel_encoding=False)
    dataset.finalize()
    (tmp / PART_META).write_text(json.dumps(meta, indent=1))
    final = work.part_dir(episode_index)
    os.replace(tmp, final)  # atomic on one file system: the part exists whole or not at all
    return final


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
