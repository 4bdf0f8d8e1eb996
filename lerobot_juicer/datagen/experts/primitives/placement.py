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

from lerobot_juicer.datagen.experts.primitives.collision import CollisionChecker, CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.motions import project_reachable
from lerobot_juicer.envs.ik import EndEffectorIK
from lerobot_juicer.envs.tasks.assembly import Assembly, Symmetry
from lerobot_juicer.transforms import make_pose, pose_distance, pose_from_quat, rotation_about


def _turns(yaws: np.ndarray, end_over_end: bool = False) -> list[np.ndarray]:
    flips = [np.eye(3)] + ([rotation_about([1, 0, 0], np.pi)] if end_over_end else [])
    return [rotation_about([0, 0, 1], y) @ f for f in flips for y in yaws]


# Rotations of the part that leave it looking the same, by symmetry: the equivalent goals.
SYMMETRY_ROTATIONS: dict[Symmetry, list[np.ndarray]] = {
    Symmetry.NONE: _turns(np.array([0.0])),
    Symmetry.SQUARE: _turns(np.arange(4) * np.pi / 2),
    Symmetry.AXIAL: _turns(np.arange(120) * 2 * np.pi / 120),
    Symmetry.CYLINDER: _turns(np.arange(90) * 2 * np.pi / 90, end_over_end=True),
    Symmetry.ANY: _turns(np.arange(120) * 2 * np.pi / 120),  # set down upright, at any turn about z
}


@dataclass(frozen=True)
class PlacementConfig:
    approach_distance: float = 0.04  # m above the goal along the insertion axis
    release_height: float = 0.002  # m short of the assembled pose: the part settles the rest
    planar_tol: float = np.deg2rad(2.0)  # 5-DoF arms: largest turn of a goal into the arm's plane
    # 5-DoF arms: the goal is turned into the arm's plane about the part's leading end (what must meet
    # the hole's mouth) rather than its origin; a long part turned about its middle misses by millimetres.
    pivot_at_leading_end: bool = False


@dataclass(frozen=True)
class Placement:
    tcp_place: np.ndarray  # tcp pose where the part is (almost) assembled
    tcp_preplace: np.ndarray  # the same, backed off along the insertion axis
    q_place: np.ndarray  # arm joints, sim units
    q_preplace: np.ndarray


def _nominal_goal(assembly: Assembly, world_from_parent: np.ndarray) -> np.ndarray:
    return world_from_parent @ pose_from_quat(assembly.rel_pos, assembly.rel_quat)


def goal_part_poses(assembly: Assembly, world_from_parent: np.ndarray) -> list[np.ndarray]:
    """Every world pose of the child that satisfies the assembly, one per symmetric turn."""
    nominal = _nominal_goal(assembly, world_from_parent)
    return [nominal @ make_pose(np.zeros(3), rot) for rot in SYMMETRY_ROTATIONS[assembly.symmetry]]


def insertion_axis(assembly: Assembly, world_from_parent: np.ndarray) -> np.ndarray:
    """The direction a child leaves its parent: the assembled child's z axis, whichever way up it goes."""
    return _nominal_goal(assembly, world_from_parent)[:3, 2]


def leading_end(vertices: np.ndarray, part_pose: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """World point of a part at `part_pose` that meets its parent first when moved against `axis`: the
    centre of its vertices (part frame) lowest along the insertion axis."""
    height = vertices @ (part_pose[:3, :3].T @ axis)
    tip = vertices[height <= height.min() + 1e-3].mean(axis=0)
    return part_pose[:3, :3] @ tip + part_pose[:3, 3]


def _pivot(
    goal: np.ndarray, axis: np.ndarray, vertices: np.ndarray | None, cfg: PlacementConfig
) -> np.ndarray:
    if cfg.pivot_at_leading_end and vertices is not None:
        return leading_end(vertices, goal, axis)
    return goal[:3, 3]


def placement_poses(
    world_from_goal: np.ndarray, part_from_tcp: np.ndarray, axis: np.ndarray, cfg: PlacementConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(place, pre-place) tcp poses for one goal pose of the part, the grasp and the insertion axis."""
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
    ik: EndEffectorIK,
    checker: CollisionChecker,
    seeds: list[np.ndarray],
    cfg: PlacementConfig,
    vertices: np.ndarray | None = None,
) -> list[Placement]:
    """Reachable, collision-free placements, closest to the first seed first.

    At the place pose the held part may touch its parent (it is going into it); at the pre-place pose
    only the grip itself touches. `vertices` (the held part's, in its frame) locate its leading end.
    """
    part_from_tcp = np.linalg.inv(held.tcp_from_part)
    inserting = CollisionQuery.allowing(held, (held.name, assembly.parent))
    carrying = CollisionQuery(held)
    axis = insertion_axis(assembly, world_from_parent)
    out = []
    for goal in goal_part_poses(assembly, world_from_parent):
        place = project_reachable(
            ik.robot, goal @ part_from_tcp, _pivot(goal, axis, vertices, cfg), cfg.planar_tol
        )
        if place is None:
            continue  # the cheap test first: most symmetric goals are out of a 5-DoF arm's reach
        place, pre = placement_poses(place @ np.linalg.inv(part_from_tcp), part_from_tcp, axis, cfg)
        q_pre = ik.reach(pre, seeds)
        if q_pre is None or not checker.is_valid(np.append(q_pre, gripper_q), carrying):
            continue
        q_place = ik.reach(place, [q_pre])
        if q_place is None or not checker.is_valid(np.append(q_place, gripper_q), inserting):
            continue
        out.append(Placement(place, pre, q_place, q_pre))
    return sorted(out, key=lambda p: float(np.max(np.abs(p.q_preplace - seeds[0]))))


def reaimed_placement(
    assembly: Assembly,
    world_from_parent: np.ndarray,
    part_from_tcp: np.ndarray,
    planned: Placement,
    robot,
    cfg: PlacementConfig,
    vertices: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """(place, pre-place) tcp poses that put a part held by a *measured* grasp where it belongs.

    A part shifts in the hand while it is carried (a leg turned upright slides a few millimetres), and
    with 1–2 mm of clearance that is the difference between inserting and landing on the rim. Of the
    equivalent goals, the nearest to the planned hand pose that the arm can hold wins, so a turn of a
    round part about its own axis costs the hand nothing. None when no near goal is within reach.
    """
    axis = insertion_axis(assembly, world_from_parent)

    def rotation_from_planned(goal: np.ndarray) -> float:
        return pose_distance(goal @ part_from_tcp, planned.tcp_place)[1]

    for goal in sorted(goal_part_poses(assembly, world_from_parent), key=rotation_from_planned)[:8]:
        hand = project_reachable(
            robot, goal @ part_from_tcp, _pivot(goal, axis, vertices, cfg), cfg.planar_tol
        )
        if hand is not None:  # 5-DoF arms: the nearest goals may be a few degrees out of the arm's plane
            return placement_poses(hand @ np.linalg.inv(part_from_tcp), part_from_tcp, axis, cfg)
    return None
