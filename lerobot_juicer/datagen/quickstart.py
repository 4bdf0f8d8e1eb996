"""The README's main job until the full pipeline lands: scripted peg-in-hole episodes on a simulated
SO-100, written through the shared runner and writer as a standard LeRobotDataset (videos for both
cameras), reloaded with stock LeRobot, plus a contact sheet PNG and a summary.

    .venv/bin/python -m lerobot_juicer.datagen.quickstart --num_episodes=2 --output_dir=outputs/quickstart

The expert is a plain end-effector waypoint script (above the peg, down, close, lift, over the hole,
down, open) turned into joint targets by the env's IK; the recorded `action` is those joint targets in
the follower's units, so the dataset has the schema of a real `so100_follower` recording.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_juicer.cli import parse_flags
from lerobot_juicer.envs.ik import matrix_to_rot6d

logger = logging.getLogger(__name__)

# m, tcp above the hole block where the peg is let go: its bottom a few millimetres into the hole, so the
# walls straighten a peg tilted in the jaws as it drops; pushed deeper, a tilted peg wedges (seeds 0-7 on
# SO-100, SO-101 and Koch: 8/8 each at 52 mm, 7/8 each at 45 mm).
RELEASE_HEIGHT = 0.052
# Gripper pointing down, fingers closing along world +y.
GRASP_ROTATION = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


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


def peg_in_hole_waypoints(env, open_gripper: float = 60.0) -> tuple[np.ndarray, int]:
    """End-effector actions (xyz, 6-D rotation, gripper) that pick the peg and drop it into the hole, and
    the step where, held still over the hole, the peg is lined up with it again."""
    from lerobot_juicer.envs.tasks.peg_in_hole import PEG_HALF

    poses = env.part_poses()
    g = env.robot.gripper
    # A jaw gripper closes against its fixed jaw: aim the tcp so that the peg's face meets that jaw.
    shift = np.array([0.0, g.closed_gap / 2 - PEG_HALF[0] - 0.0005, 0.0])
    peg, hole = poses["peg"][0] + shift, poses["hole_block"][0] + shift
    grasp_z = peg[2] + PEG_HALF[2] - 0.012
    r6 = matrix_to_rot6d(GRASP_ROTATION)
    plan: list[np.ndarray] = []
    current = env.ee_pose()
    pos, grip = current[:3], 30.0

    def move(target, gripper, steps):
        nonlocal pos, grip
        for k in range(1, steps + 1):
            a = k / steps
            plan.append(
                np.concatenate([pos + a * (np.asarray(target) - pos), r6, [grip + a * (gripper - grip)]])
            )
        pos, grip = np.asarray(target, float), gripper

    move(peg + [0, 0, 0.07], open_gripper, 30)
    move([peg[0], peg[1], grasp_z], open_gripper, 30)
    move([peg[0], peg[1], grasp_z], 0.0, 15)
    move(peg + [0, 0, 0.09], 0.0, 30)
    move(hole + [0, 0, 0.09], 0.0, 40)
    move(hole + [0, 0, 0.09], 0.0, 10)  # come to rest: a moving hand lags its targets
    descent = len(plan)
    move(hole + [0, 0, RELEASE_HEIGHT], 0.0, 45)
    move(hole + [0, 0, RELEASE_HEIGHT], open_gripper, 15)
    return np.array(plan), descent


class PegWaypointExpert:
    """The waypoint script as an `Expert`: each end-effector waypoint becomes a joint target through IK.

    Held still over the hole, it lines the peg's bottom up with the hole from where the peg really is:
    the peg tilts a few degrees in the jaws and the hand tracks its targets to about a millimetre, while
    the hole leaves 0.75 mm a side, so the open-loop script landed some pegs on the rim.
    """

    def reset(self, env, rng) -> None:
        self.env, self.i = env, 0
        self.plan, self.align_at = peg_in_hole_waypoints(env)

    def act(self, observation):
        from lerobot_juicer.envs.ik import rot6d_to_matrix

        if self.i >= len(self.plan):
            return None
        if self.i == self.align_at:
            self.plan[self.i :, :2] += _peg_bottom_off_hole(self.env)
        ee = self.plan[self.i]
        self.i += 1
        return self.env.joint_target_for_pose(ee[:3], rot6d_to_matrix(ee[3:9]), ee[-1])


def _peg_bottom_off_hole(env) -> np.ndarray:
    """How far (xy) the peg's bottom face is from the hole's axis: a tilted peg's centre misleads."""
    from lerobot_juicer.datagen.primitives.poses import pose_from_quat
    from lerobot_juicer.envs.tasks.peg_in_hole import PEG_HALF

    poses = env.part_poses()
    peg = pose_from_quat(*poses["peg"])
    bottom = peg[:3, 3] - peg[:3, 2] * PEG_HALF[2]
    return (poses["hole_block"][0] - bottom)[:2]


@dataclass(frozen=True)
class PegWaypointFactory:
    def __call__(self, env) -> PegWaypointExpert:
        return PegWaypointExpert()


def run(cfg: QuickstartConfig) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_juicer.datagen.demos import env_kwargs_for_generation
    from lerobot_juicer.datagen.runner import GenerationConfig, generate
    from lerobot_juicer.datagen.sources import ExpertSource
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
    from lerobot_juicer.envs.robot_catalog import get_robot

    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole",
        robot=cfg.robot,
        observation_height=cfg.image_size,
        observation_width=cfg.image_size,
    )
    root = cfg.output_dir / "dataset"
    gen = GenerationConfig(
        num_episodes=cfg.num_episodes,
        repo_id=cfg.repo_id,
        root=root,
        seed=cfg.seed,
        overwrite=cfg.overwrite,
        keep_failures=True,
        max_attempts=1,
    )
    report = generate(
        gen,
        env_kwargs_for_generation(env_cfg),
        env_cfg.dataset_features(),
        env_cfg.fps,
        get_robot(cfg.robot).lerobot_robot_type,
        ExpertSource(PegWaypointFactory()),
        generator="quickstart (scripted peg-in-hole)",
    )
    reloaded = LeRobotDataset(cfg.repo_id, root=root)
    _contact_sheet(reloaded, cfg.output_dir / "contact_sheet.png")
    return {
        "episodes": reloaded.num_episodes,
        "frames": reloaded.num_frames,
        "success_rate": report.success_rate,
        "frames_per_s": report.frames_per_s,
        "features": sorted(reloaded.features),
        "dataset": str(root),
        "videos": sorted(str(p.relative_to(root)) for p in root.rglob("*.mp4")),
    }


def _contact_sheet(dataset, path: Path, n: int = 6) -> None:
    """Front over wrist camera at `n` moments of the first episode, decoded back from the dataset's videos."""
    from PIL import Image

    length = int(dataset.meta.episodes["length"][0])
    columns = []
    for i in np.linspace(0, length - 1, n).astype(int):
        frame = dataset[int(i)]
        images = [frame[f"observation.images.{c}"].permute(1, 2, 0).numpy() for c in ("front", "wrist")]
        columns.append((np.concatenate(images, axis=0) * 255).round().astype(np.uint8))
    Image.fromarray(np.concatenate(columns, axis=1)).save(path)


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)  # aggregation chatter
    cfg = parse_flags(QuickstartConfig)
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


if __name__ == "__main__":
    main()
