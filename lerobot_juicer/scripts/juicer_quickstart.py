"""`juicer-quickstart`: a two-minute look at the data side. Scripted peg-in-hole episodes on a simulated
SO-100, written through the shared runner and writer as a standard LeRobotDataset (videos for both
cameras), reloaded with stock LeRobot, plus a contact sheet PNG and a summary.

    juicer-quickstart --num_episodes=2 --output_dir=outputs/quickstart

The expert is the waypoint script of `datagen/experts/peg_waypoints.py`; the recorded `action` is joint
targets in the follower's units, so the dataset has the schema of a real `so100_follower` recording.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser

from lerobot_juicer.scripts.parsing import run_command

logger = logging.getLogger(__name__)


@dataclass
class QuickstartConfig:
    # Robot: so100, so101 or koch (jaw grippers).
    robot: str = "so100"
    num_episodes: int = 2
    seed: int = 0
    # Camera image size (both cameras).
    image_size: int = 128
    output_dir: Path = Path("outputs/quickstart")
    repo_id: str = "local/juicer_quickstart"
    # Replace an existing output folder.
    overwrite: bool = True


def run(cfg: QuickstartConfig) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate_for_env
    from lerobot_juicer.datagen.dataset.pictures import save_contact_sheet
    from lerobot_juicer.datagen.experts.peg_waypoints import PegWaypointFactory
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole",
        robot=cfg.robot,
        observation_height=cfg.image_size,
        observation_width=cfg.image_size,
    )
    root = cfg.output_dir / "dataset"
    gen = GenerationConfig(
        dataset=DatasetConfig(repo_id=cfg.repo_id, root=root, num_episodes=cfg.num_episodes),
        seed=cfg.seed,
        overwrite=cfg.overwrite,
        keep_failures=True,
        max_attempts=1,
    )
    producer = ExpertProducer(PegWaypointFactory())
    report = generate_for_env(gen, env_cfg, producer, generator="quickstart (scripted peg-in-hole)")
    reloaded = LeRobotDataset(cfg.repo_id, root=root)
    # Front over wrist camera at six moments of the first episode, decoded back from the dataset's videos.
    save_contact_sheet(reloaded, cfg.output_dir / "contact_sheet.png")
    return {
        "episodes": reloaded.num_episodes,
        "frames": reloaded.num_frames,
        "success_rate": report.success_rate,
        "frames_per_s": report.frames_per_s,
        "features": sorted(reloaded.features),
        "dataset": str(root),
        "videos": sorted(str(p.relative_to(root)) for p in root.rglob("*.mp4")),
    }


@parser.wrap()
def quickstart(cfg: QuickstartConfig) -> dict:
    summary = run(cfg)
    lines = [
        f"wrote {summary['episodes']} episodes / {summary['frames']} frames to {summary['dataset']}",
        f"scripted success rate {summary['success_rate']:.0%}, {summary['frames_per_s']:.0f} frames/s "
        "(simulation, rendering and writing)",
        f"features: {', '.join(summary['features'])}",
        f"videos: {', '.join(summary['videos'])}",
        f"contact sheet: {cfg.output_dir / 'contact_sheet.png'}",
    ]
    logger.info("\n".join(lines))
    return summary


def main() -> None:
    run_command(quickstart)


if __name__ == "__main__":
    main()
