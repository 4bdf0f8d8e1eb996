"""What every generator is told (`GenerationConfig`) and what it reports back (`GenerationReport`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs.video import RGBEncoderConfig, rgb_encoder_defaults

SEED_STRIDE = 100_003  # retry seeds: far apart, so retries never collide with other episodes' seeds


def dataset_root(repo_id: str, root: Path | str | None) -> Path:
    """A dataset's local folder: `root` when given, else LeRobot's cache folder for `repo_id`."""
    if root is not None:
        return Path(root)
    from lerobot.utils.constants import HF_LEROBOT_HOME

    return Path(HF_LEROBOT_HOME) / repo_id


def _positive(flag: str, value: int) -> None:
    if value <= 0:
        raise ValueError(f"--{flag} must be a positive integer, got {value}")


@dataclass
class DatasetConfig:
    """The dataset a generator writes (`--dataset.*`, as in `lerobot-record`)."""

    # Dataset repo id (`user/name`): the Hub target and, by default, the local folder name.
    repo_id: str = "local/juicer_demos"
    # Local dataset folder; defaults to $HF_LEROBOT_HOME/<repo_id>.
    root: Path | None = None
    num_episodes: int = 10
    push_to_hub: bool = False
    private: bool = False
    # Camera video encoding (LeRobot's `RGBEncoderConfig`): AV1 by default, the Hub's format;
    # `--dataset.rgb_encoder.vcodec=h264 --dataset.rgb_encoder.preset=veryfast` encodes faster, larger files.
    rgb_encoder: RGBEncoderConfig = field(default_factory=rgb_encoder_defaults)

    def __post_init__(self):
        _positive("dataset.num_episodes", self.num_episodes)

    def local_root(self) -> Path:
        return dataset_root(self.repo_id, self.root)


@dataclass
class DatasetRef:
    """An existing dataset: a Hub repo id plus an optional local folder, as LeRobot's scripts name one."""

    # Repo id (`user/name`). Without a local root it is looked up in $HF_LEROBOT_HOME, then on the Hub.
    repo_id: str = ""
    # Local dataset folder (a LeRobotDataset v3 with meta/info.json).
    root: Path | None = None

    def local_root(self) -> Path:
        return dataset_root(self.repo_id, self.root)

    def resolve(self, flag: str) -> tuple[Path, str]:
        """(local folder, repo id) of the dataset, downloading it from the Hub when it is not local.

        `flag` is how the user named it (`input`, `dataset`), for the error messages.
        """
        if not self.repo_id and self.root is None:
            raise ValueError(
                f"--{flag}.repo_id is required (a Hub repo id), with --{flag}.root for a local folder"
            )
        root = self.local_root()
        repo_id = self.repo_id or f"local/{root.name}"
        if (root / "meta" / "info.json").is_file():
            return root, repo_id
        if self.root is not None:
            raise ValueError(
                f"no LeRobot dataset at --{flag}.root={root} (meta/info.json is missing): pass a dataset "
                "folder, or record one first (juicer-demos --dataset.root=…)"
            )
        try:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            return Path(LeRobotDataset(self.repo_id).root), self.repo_id
        except Exception as e:
            raise ValueError(
                f"could not load --{flag}.repo_id={self.repo_id} from the Hub ({type(e).__name__}: {e}); "
                f"offline, pass its local folder with --{flag}.root=…"
            ) from e


@dataclass
class RayConfig:
    """`--ray.*`: run the episodes as tasks on a Ray cluster instead of `--num_workers` local processes."""

    # `host:port` of the cluster's head (what `ray start --head` prints), or `auto` on one of its nodes;
    # empty: no Ray, the episodes run in local worker processes.
    address: str | None = None
    # Resources one task holds: CPUs, and GPUs (juicer-harvest with --policy.device=cuda).
    num_cpus: float = 1.0
    num_gpus: float = 0.0
    # Consecutive episodes per task (juicer-harvest uses its --batch_size).
    episodes_per_task: int = 1
    # Times a task whose worker process or node died is run again, elsewhere.
    max_retries: int = 3

    def __post_init__(self):
        _positive("ray.episodes_per_task", self.episodes_per_task)
        if self.num_cpus < 0 or self.num_gpus < 0 or self.max_retries < 0:
            raise ValueError("--ray.num_cpus, --ray.num_gpus and --ray.max_retries must not be negative")


@dataclass
class GenerationConfig:
    """Flags every generator shares: `--dataset.*` and how the episodes are made."""

    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    num_workers: int = 1
    seed: int = 0
    # Continue an interrupted run: completed episodes are kept, the one in flight is redone.
    resume: bool = False
    # Replace an existing dataset folder.
    overwrite: bool = False
    # Attempts per episode (each with a fresh seed) before it is counted as failed.
    max_attempts: int = 3
    # Keep unsuccessful episodes too (they carry `success=false` in the card's counts).
    keep_failures: bool = False
    ray: RayConfig = field(default_factory=RayConfig)

    def __post_init__(self):
        _positive("num_workers", self.num_workers)
        _positive("max_attempts", self.max_attempts)
        if self.ray.address and self.num_workers != 1:
            raise ValueError(
                "--num_workers is for local worker processes; with --ray.address the cluster's CPUs "
                "run the episodes: drop --num_workers"
            )


@dataclass
class GenerationReport:
    root: Path
    episodes_written: int = 0
    episodes_failed: int = 0
    attempts: int = 0
    successes: int = 0
    frames: int = 0
    seconds: float = 0.0
    pushed: bool | None = None
    failure_reasons: dict[str, int] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return self.successes / max(self.attempts, 1)

    @property
    def frames_per_s(self) -> float:
        return self.frames / max(self.seconds, 1e-9)

    def summary(self, kept: str = "episodes") -> str:
        """One line for the end of a command: what was kept, the success rate and the rejections."""
        reasons = ", ".join(
            f"{r} ({n})" for r, n in sorted(self.failure_reasons.items(), key=lambda kv: -kv[1])
        )
        return (
            f"{self.episodes_written} {kept} at {self.root}: success {100 * self.success_rate:.0f}% over "
            f"{self.attempts} attempts, {self.frames_per_s:.0f} frames/s; rejections: {reasons or 'none'}"
        )
