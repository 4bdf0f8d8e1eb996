"""The README's main job until the full pipeline lands: scripted peg-in-hole episodes on a simulated
SO-100, written as a standard LeRobotDataset (videos for both cameras), reloaded with stock LeRobot,
plus a contact sheet PNG and a summary.

    .venv/bin/python -m lerobot_juicer.datagen.quickstart --num_episodes=2 --output_dir=outputs/quickstart

The expert is a plain end-effector waypoint script (above the peg, down, close, lift, over the hole,
down, open) driven through the env's IK; the recorded `action` is the joint targets that IK produced,
in the follower's units, so the dataset has the schema of a real `so100_follower` recording.
"""

from __future__ import annotations

import logging
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import draccus
import numpy as np
from tqdm import tqdm

from lerobot_juicer.envs.ik import matrix_to_rot6d

logger = logging.getLogger(__name__)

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


def peg_in_hole_waypoints(env, open_gripper: float = 60.0) -> list[np.ndarray]:
    """End-effector actions (xyz, 6-D rotation, gripper) that pick the peg and drop it into the hole."""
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
    move(hole + [0, 0, 0.045], 0.0, 45)
    move(hole + [0, 0, 0.045], open_gripper, 15)
    return plan


def run(cfg: QuickstartConfig) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    if cfg.num_episodes <= 0:
        raise ValueError(f"num_episodes must be positive, got {cfg.num_episodes}")
    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole",
        robot=cfg.robot,
        observation_height=cfg.image_size,
        observation_width=cfg.image_size,
    )
    root = cfg.output_dir / "dataset"
    if root.exists():
        if not cfg.overwrite:
            raise FileExistsError(f"{root} exists; pass --overwrite=true to replace it")
        shutil.rmtree(root)
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    env = JuicerAssemblyEnv(
        task="peg_in_hole",
        robot=cfg.robot,
        action_space="ee",
        image_size=(cfg.image_size, cfg.image_size),
        terminate_on_success=False,
    )
    dataset = LeRobotDataset.create(
        cfg.repo_id,
        fps=env_cfg.fps,
        features=env_cfg.dataset_features(),
        root=root,
        robot_type=env.robot.lerobot_robot_type,
    )
    successes, frames, sheet = [], 0, []
    start = time.perf_counter()
    bar = tqdm(range(cfg.num_episodes), desc="scripted episodes", unit="ep")
    for episode in bar:
        obs, _ = env.reset(seed=cfg.seed + episode)
        plan = peg_in_hole_waypoints(env)
        success = False
        for step, ee_action in enumerate(plan):
            next_obs, _, _, _, info = env.step(ee_action)
            joint_action = env.robot.to_real(env.data.ctrl[env._act]).astype(np.float32)
            dataset.add_frame(
                {
                    "observation.state": obs["agent_pos"].astype(np.float32),
                    "observation.images.front": obs["pixels"]["front"],
                    "observation.images.wrist": obs["pixels"]["wrist"],
                    "action": joint_action,
                    "task": env.task_description,
                }
            )
            if episode == 0 and step % (len(plan) // 5) == 0:
                sheet.append(np.concatenate([obs["pixels"]["front"], obs["pixels"]["wrist"]], axis=0))
            obs, success = next_obs, info["is_success"]
        dataset.save_episode()
        frames += len(plan)
        successes.append(success)
        bar.set_postfix(
            success=f"{np.mean(successes):.0%}", fps=f"{frames / (time.perf_counter() - start):.0f}"
        )
    dataset.finalize()
    elapsed = time.perf_counter() - start

    from PIL import Image

    Image.fromarray(np.concatenate(sheet, axis=1)).save(cfg.output_dir / "contact_sheet.png")
    reloaded = LeRobotDataset(cfg.repo_id, root=root)
    summary = {
        "episodes": reloaded.num_episodes,
        "frames": reloaded.num_frames,
        "success_rate": float(np.mean(successes)),
        "frames_per_s": frames / elapsed,
        "features": sorted(reloaded.features),
        "dataset": str(root),
        "videos": sorted(str(p.relative_to(root)) for p in root.rglob("*.mp4")),
    }
    return summary


def main() -> None:
    logging.basicConfig(level=logging.INFO)
    cfg = draccus.parse(QuickstartConfig)
    summary = run(cfg)
    lines = [
        f"wrote {summary['episodes']} episodes / {summary['frames']} frames to {summary['dataset']}",
        f"scripted success rate {summary['success_rate']:.0%}, {summary['frames_per_s']:.0f} frames/s (sim+render+write)",
        f"features: {', '.join(summary['features'])}",
        f"videos: {', '.join(summary['videos'])}",
        f"contact sheet: {cfg.output_dir / 'contact_sheet.png'}",
    ]
    logger.info("\n".join(lines))


if __name__ == "__main__":
    main()
