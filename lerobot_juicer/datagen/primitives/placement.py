"""Where the hand must be to put a held part in its assembled pose, and the approach above it.

The goal comes from the task's own success definition (`task_impl.assemblies`: the child's pose
relative to its parent), so an expert places a part exactly where the success check wants it. A
symmetric part (square peg, round leg) has several equivalent goals; each is a candidate, and the
one the arm reaches without collision and closest to where it already is wins — on a 5-DoF arm only
a few of the equivalent orientations are reachable at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_juicer.datagen.primitives.collision import CollisionChecker, CollisionQuery, HeldPart
from lerobot_juicer.datagen.primitives.motions import ArmIK, project_reachable
from lerobot_juicer.datagen.primitives.poses import make_pose, pose_from_quat, rotation_about
from lerobot_juicer.envs.tasks.base import Assembly, Symmetry

# Rotations about the part's z axis that leave it looking the same, by symmetry.
SYMMETRY_YAWS: dict[Symmetry, np.ndarray] = {
    Symmetry.NONE: np.array([0.0]),
    Symmetry.SQUARE: np.arange(4) * np.pi / 2,
    Symmetry.AXIAL: np.arange(120) * 2 * np.pi / 120,
}


@dataclass(frozen=True)
class PlacementConfig:
    approach_distance: float = 0.04  # m above the goal along the insertion axis
    release_height: float = 0.002  # m short of the assembled pose: the part settles the rest
    planar_tol: float = np.deg2rad(2.0)  # 5-DoF arms: largest turn of a goal into the arm's plane


@dataclass(frozen=True)
class Placement:
    tcp_place: np.ndarray  # tcp pose where the part is (almost) assembled
    tcp_preplace: np.ndarray  # the same, backed off along the insertion axis
    q_place: np.ndarray  # arm joints, sim units
    q_preplace: np.ndarray


def goal_part_poses(assembly: Assembly, world_from_parent: np.ndarray) -> list[np.ndarray]:
    """Every world pose of the child that satisfies the assembly, one per symmetric yaw."""
    nominal = world_from_parent @ pose_from_quat(assembly.rel_pos, assembly.rel_quat)
    return [
        nominal @ make_pose(np.zeros(3), rotation_about([0, 0, 1], y))
        for y in SYMMETRY_YAWS[assembly.symmetry]
    ]


def placement_poses(
    world_from_goal: np.ndarray, part_from_tcp: np.ndarray, cfg: PlacementConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(place, pre-place) tcp poses for one goal pose of the part and the grasp transform."""
    axis = world_from_goal[:3, 2]  # the assemblies insert along the child's z axis
    place = world_from_goal @ part_from_tcp
    place[:3, 3] += axis * cfg.release_height
    pre = place.copy()
    pre[:3, 3] += axis * cfg.approach_distance
    return place, pre


def feasible_placements(
    assembly: Assembly,
    world_from_parent: np.ndarray,
    held: HeldPart,
    gripper_q: float,
    ik: ArmIK,
    checker: CollisionChecker,
    seeds: list[np.ndarray],
    cfg: PlacementConfig,
) -> list[Placement]:
    """Reachable, collision-free placements, closest to the first seed first.

    At the place pose the held part may touch its parent (it is going into it); at the pre-place pose
    only the grip itself touches.
    """
    part_from_tcp = np.linalg.inv(held.tcp_from_part)
    inserting = CollisionQuery.allowing(held, (held.name, assembly.parent))
    carrying = CollisionQuery(held)
    out = []
    for goal in goal_part_poses(assembly, world_from_parent):
        place = project_reachable(ik.robot, goal @ part_from_tcp, goal[:3, 3], cfg.planar_tol)
        if place is None:
            continue  # the cheap test first: most symmetric goals are out of a 5-DoF arm's reach
        place, pre = placement_poses(place @ np.linalg.inv(part_from_tcp), part_from_tcp, cfg)
        q_pre = ik.solve(pre, seeds)
        if q_pre is None or not checker.is_valid(np.append(q_pre, gripper_q), carrying):
            continue
        q_place = ik.solve(place, [q_pre])
        if q_place is None or not checker.is_valid(np.append(q_place, gripper_q), inserting):
            continue
        out.append(Placement(place, pre, q_place, q_pre))
    return sorted(out, key=lambda p: float(np.max(np.abs(p.q_preplace - seeds[0]))))
