"""`peg_in_hole`: one short, tight insertion — the quick task for tests and experiments."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.assembly import Assembly, AssemblyTask, Symmetry
from lerobot_juicer.envs.tasks.base import PartInfo, Randomness, register_task, scatter, yaw_quat
from lerobot_juicer.envs.tasks.geometry import add_box, add_part_body, add_square_socket

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec

PEG_HALF = (0.007, 0.007, 0.025)  # 14 mm square, 50 mm tall
HOLE_DEPTH = 0.025
WALL = 0.008


@register_task("peg_in_hole", "PegInHole")
class PegInHole(AssemblyTask):
    episode_seconds = 15.0
    parts = [PartInfo("peg", "peg", movable=True), PartInfo("hole_block", "fixture", movable=False)]
    # The peg stands on the table inside the block, whose body origin is on the table surface.
    assemblies = [Assembly("peg", "hole_block", (0.0, 0.0, PEG_HALF[2]), symmetry=Symmetry.SQUARE)]

    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:
        peg = add_part_body(spec.worldbody, "peg", movable=True)
        add_box(peg, PEG_HALF, rgba=(0.85, 0.2, 0.2, 1), mass=0.02, name="peg")
        block = add_part_body(spec.worldbody, "hole_block", movable=False)
        add_square_socket(
            block, (0, 0, 0), PEG_HALF[0] + self.clearance / 2, WALL, HOLE_DEPTH, rgba=(0.25, 0.4, 0.8, 1)
        )

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        c = np.array([*robot.workspace_center, 0.0])
        r = robot.workspace_radius
        hole_pos, hole_yaw = scatter(c + [0, 0.45 * r, 0], robot, rng, randomness)
        peg_pos, peg_yaw = scatter(c + [0, -0.45 * r, PEG_HALF[2]], robot, rng, randomness)
        return {"hole_block": (hole_pos, yaw_quat(hole_yaw)), "peg": (peg_pos, yaw_quat(peg_yaw))}
