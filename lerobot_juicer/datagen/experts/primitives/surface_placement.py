"""Setting a held object down over a link's upward-facing surface and letting it drop there.

ScalingUp's place-on-link primitive: sample points of the target link's surface whose outward normal
points up, hold the object a random height above one of them with a random turn about the vertical,
and let go. Here the held object's box (its bottom face's centre) is what goes over the point, so
the object, not the hand, lands where the point is. A candidate is feasible when the arm reaches the
place pose and the pre-place pose straight above it, both free of collisions with the object
rigidly attached to the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import CollisionChecker, CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.motions import out_of_reach, project_reachable
from lerobot_juicer.envs.ik import EndEffectorIK
from lerobot_juicer.transforms import invert, make_pose, rotation_about


@dataclass(frozen=True)
class SurfacePlacementConfig:
    """ScalingUp's placement constants; lengths in metres at layout scale 1 (multiplied by the scale)."""

    candidates: int = 500  # surface samples drawn per attempt, before the upward filter
    min_normal_z: float = 0.95
    height: tuple[float, float] = (0.02, 0.15)  # the object's bottom above the surface point
    preplace: tuple[float, float] = (0.05, 0.35)  # the pre-place pose above the place pose
    planar_tol: float = np.deg2rad(10.0)  # 5-DoF arms: largest turn of a pose into the arm's plane


@dataclass(frozen=True)
class SurfacePlacement:
    point: np.ndarray  # the surface point, world
    tcp_place: np.ndarray
    tcp_preplace: np.ndarray
    q_place: np.ndarray  # arm joints, sim units
    q_preplace: np.ndarray


def drop_pose(
    world_from_object: np.ndarray, vertices: np.ndarray, point: np.ndarray, height: float, yaw: float
) -> np.ndarray:
    """The object's pose turned by `yaw` about the vertical, its box's bottom centre `height` above
    `point` (`vertices`: the object's geometry in its own frame)."""
    rot = rotation_about([0.0, 0.0, 1.0], yaw) @ world_from_object[:3, :3]
    turned = vertices @ rot.T
    lo, hi = turned.min(axis=0), turned.max(axis=0)
    centre = (lo + hi) / 2
    position = np.array([point[0] - centre[0], point[1] - centre[1], point[2] + height - lo[2]])
    return make_pose(position, rot)


def feasible_surface_placements(
    held: HeldPart,
    world_from_object: np.ndarray,
    vertices: np.ndarray,
    points: np.ndarray,
    rng: np.random.Generator,
    ik: EndEffectorIK,
    checker: CollisionChecker,
    gripper_q: float,
    seeds: list[np.ndarray],
    cfg: SurfacePlacementConfig,
    scale: float,
    limit: int,
) -> list[SurfacePlacement]:
    """The first `limit` of the points (in a random order, each with a random height, turn and
    pre-place distance) whose place and pre-place poses the arm reaches without collisions."""
    object_from_tcp = invert(held.tcp_from_part)
    carrying = CollisionQuery(held)
    out = []
    for i in rng.permutation(len(points)):
        height = rng.uniform(*cfg.height) * scale
        yaw = rng.uniform(-np.pi, np.pi)
        lift = rng.uniform(*cfg.preplace) * scale
        if out_of_reach(ik.robot, points[i]):
            continue
        goal = drop_pose(world_from_object, vertices, points[i], height, yaw)
        place = project_reachable(ik.robot, goal @ object_from_tcp, goal[:3, 3], cfg.planar_tol)
        if place is None:
            continue
        pre = place.copy()
        pre[2, 3] += lift
        q_pre = ik.reach(pre, seeds)
        if q_pre is None or not checker.is_valid(np.append(q_pre, gripper_q), carrying):
            continue
        q_place = ik.reach(place, [q_pre])
        if q_place is None or not checker.is_valid(np.append(q_place, gripper_q), carrying):
            continue
        out.append(SurfacePlacement(points[i].copy(), place, pre, q_place, q_pre))
        if len(out) >= limit:
            break
    return out
