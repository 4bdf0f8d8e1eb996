"""Setting a held object down over a link's upward-facing surface and letting it drop there.

ScalingUp's place-on-link primitive: sample points of the target link's surface whose outward normal
points up, hold the object a random height above one of them with a random turn about the vertical,
and let go. A candidate is feasible when the arm reaches the place pose and the pre-place pose
straight above it, both free of collisions with the object rigidly attached to the hand. Changed from
ScalingUp: the held object's box (its bottom face's centre), not the hand, goes over the point; the
points are tried from the lowest surface up, not in a random order (`lowest_first`); each point gets
several random turns, the first where the object alone fits is kept (a narrow opening needs the
right one), after sliding it off the walls it overlaps while the surface stays under it (`slide_free`);
a 5-DoF arm draws its turn among those it can hold and leans the object outward where it
reaches nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import CollisionChecker, CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.motions import out_of_reach, project_reachable
from lerobot_juicer.envs.ik import EndEffectorIK
from lerobot_juicer.transforms import invert, make_pose, rotation_about

MIN_SIDEWAYS = 0.5  # sin of the least lean from vertical of an overlap's way out that a slide may clear


@dataclass(frozen=True)
class SurfacePlacementConfig:
    """ScalingUp's placement constants; lengths in metres at layout scale 1 (multiplied by the scale)."""

    candidates: int = 500  # surface samples drawn per attempt, before the upward filter
    min_normal_z: float = 0.95
    height: tuple[float, float] = (0.02, 0.15)  # the object's bottom above the surface point
    preplace: tuple[float, float] = (0.05, 0.35)  # the pre-place pose above the place pose
    planar_tol: float = np.deg2rad(10.0)  # 5-DoF arms: largest turn of a pose into the arm's plane
    # 5-DoF arms: leans (rad) of the held object tried in turn where the arm reaches no point holding it
    # as grasped (a hand straight down reaches less far than one pointing forward).
    tilts: tuple[float, ...] = (0.0, np.deg2rad(25.0), np.deg2rad(50.0))
    band: float = 0.01  # points are tried lowest first, in a random order within bands this high
    yaw_tries: int = 8  # random turns tried per point for one the object fits in (a cheap test, no IK)
    # A drop pose that overlaps a wall is slid out of its deepest overlap, sideways, up to `nudges` times
    # and `max_nudge` in all, and kept while the surface still lies under it (an upward point of its
    # height band within `support_gap`): a narrow container's floor is mostly too near a wall for the
    # object's centre.
    nudges: int = 4
    max_nudge: float = 0.08
    support_gap: float = 0.02
    nudge_margin: float = 0.002  # clearance added to each slide
    # Points nearest the middle of their height band first and the object's own turn tried first, so
    # that one scene's placement is like the next one's (a demonstrator's habit); False: ScalingUp's
    # random order and turns.
    central: bool = False


@dataclass(frozen=True)
class SurfacePlacement:
    point: np.ndarray  # the surface point, world
    tcp_place: np.ndarray
    tcp_preplace: np.ndarray
    q_place: np.ndarray  # arm joints, sim units
    q_preplace: np.ndarray


def drop_pose(
    world_from_object: np.ndarray,
    vertices: np.ndarray,
    point: np.ndarray,
    height: float,
    yaw: float,
    tilt: float = 0.0,
) -> np.ndarray:
    """The object's pose turned by `yaw` about the vertical (then leaned by `tilt` away from the arm's
    base, see `lean`), its box's bottom centre `height` above `point` (`vertices`: the object's
    geometry in its own frame)."""
    rot = lean(point, tilt) @ rotation_about([0.0, 0.0, 1.0], yaw) @ world_from_object[:3, :3]
    turned = vertices @ rot.T
    lo, hi = turned.min(axis=0), turned.max(axis=0)
    centre = (lo + hi) / 2
    position = np.array([point[0] - centre[0], point[1] - centre[1], point[2] + height - lo[2]])
    return make_pose(position, rot)


def lowest_first(
    points: np.ndarray, band: float, rng: np.random.Generator, central: bool = False
) -> np.ndarray:
    """Indices of the points from the lowest surface up, in a random order within each `band` of height
    (`central`: nearest the band's horizontal middle first): in a container its floor comes before the
    tops of its walls, off which a dropped object tips."""
    if not len(points):
        return np.zeros(0, dtype=int)
    heights = np.floor((points[:, 2] - points[:, 2].min()) / band)
    if not central:
        return np.lexsort((rng.permutation(len(points)), heights))
    within = np.empty(len(points))
    for level in np.unique(heights):
        members = heights == level
        middle = points[members, :2].mean(axis=0)
        within[members] = np.linalg.norm(points[members, :2] - middle, axis=1)
    return np.lexsort((within, heights))


def lean(point: np.ndarray, tilt: float) -> np.ndarray:
    """The rotation that tips what is held at `point` by `tilt` (rad) about the horizontal axis across
    the arm's plane, so that a hand pointing down there leans its approach outward, away from the base:
    how a 5-DoF arm reaches further than it can straight down."""
    if tilt == 0.0:
        return np.eye(3)
    radial = np.array([point[0], point[1], 0.0])
    across = np.cross([0.0, 0.0, 1.0], radial / max(np.linalg.norm(radial), 1e-9))
    return rotation_about(across, -tilt)


def arm_plane_yaw(robot, approach: np.ndarray, position: np.ndarray, yaw: float, max_angle: float) -> float:
    """For a 5-DoF arm, the turn about the vertical nearest `yaw` that keeps a tilted `approach` in the
    arm's plane at `position` (the other turns are out of its reach); `yaw` itself for arms with 6+
    joints and for approaches within `max_angle` of vertical, which any turn keeps in the plane."""
    horizontal = np.hypot(approach[0], approach[1])
    if len(robot.joints) >= 6 or horizontal < np.sin(max_angle):
        return yaw
    radial = np.arctan2(position[1], position[0])
    base = radial - np.arctan2(approach[1], approach[0])
    options = np.array([base, base + np.pi])
    gap = np.abs((options - yaw + np.pi) % (2 * np.pi) - np.pi)
    return float(options[np.argmin(gap)])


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
    """The first `limit` of the points (in a random order, or `cfg.central`'s; each with a random
    height, turn and pre-place distance) whose place and pre-place poses the arm reaches without
    collisions. A 5-DoF arm's turn is drawn among those it can hold (`arm_plane_yaw`); where it reaches no
    point with the object as it holds it, the points are tried again leaning it by each of `cfg.tilts`
    (`lean`)."""
    tilts = cfg.tilts if len(ik.robot.joints) < 6 else (0.0,)
    out: list[SurfacePlacement] = []
    for tilt in tilts:
        out = _placements(
            held,
            world_from_object,
            vertices,
            points,
            rng,
            ik,
            checker,
            gripper_q,
            seeds,
            cfg,
            scale,
            limit,
            tilt,
        )
        if out:
            break
    return out


def _placements(
    held, world_from_object, vertices, points, rng, ik, checker, gripper_q, seeds, cfg, scale, limit, tilt
):
    object_from_tcp = invert(held.tcp_from_part)
    approach = (world_from_object @ object_from_tcp)[:3, 2]
    carrying = CollisionQuery(held)
    out = []
    for i in lowest_first(points, cfg.band * scale, rng, cfg.central):
        height = rng.uniform(*cfg.height) * scale
        yaws = rng.uniform(-np.pi, np.pi, cfg.yaw_tries)
        if cfg.central:
            yaws[0] = 0.0  # the object as it is held
        lift = rng.uniform(*cfg.preplace) * scale
        if out_of_reach(ik.robot, points[i]):
            continue
        support = points[np.abs(points[:, 2] - points[i, 2]) < cfg.band * scale]
        found = _free_goal(
            held.name,
            world_from_object,
            vertices,
            points[i],
            height,
            yaws,
            tilt,
            approach,
            ik,
            checker,
            cfg,
            support,
            scale,
        )
        if found is None:
            continue
        goal, point = found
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
        out.append(SurfacePlacement(point, place, pre, q_place, q_pre))
        if len(out) >= limit:
            break
    return out


def _free_goal(
    name, world_from_object, vertices, point, height, yaws, tilt, approach, ik, checker, cfg, support, scale
):
    """`slide_free`'s pose and point for the first of the turns whose drop pose over `point` it clears."""
    for yaw in yaws:
        turn = arm_plane_yaw(ik.robot, approach, point, float(yaw), cfg.planar_tol)
        goal = drop_pose(world_from_object, vertices, point, height, turn, tilt)
        found = slide_free(name, goal, point, checker, support, cfg, scale)
        if found is not None:
            return found
    return None


def slide_free(
    name: str,
    goal: np.ndarray,
    point: np.ndarray,
    checker: CollisionChecker,
    support: np.ndarray,
    cfg: SurfacePlacementConfig,
    scale: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """`goal` (the object over the surface `point`) moved sideways out of the overlaps of the object
    posed there, its deepest first: the pose where it touches nothing and the surface point under it
    then, or None when the slide would take that point away from the `support` points (its surface) or
    past `cfg.max_nudge`, or an overlap is from above or below (no slide clears it)."""
    slid = goal.copy()
    for _ in range(cfg.nudges + 1):
        pushes = checker.part_penetrations(name, slid)
        if not len(pushes):
            under = point + np.append(slid[:2, 3] - goal[:2, 3], 0.0)
            gap = np.min(np.linalg.norm(support[:, :2] - under[:2], axis=1))
            return (slid, under) if gap <= cfg.support_gap * scale else None
        push = pushes[np.argmax(np.linalg.norm(pushes, axis=1))]
        depth, sideways = float(np.linalg.norm(push)), float(np.linalg.norm(push[:2]))
        if sideways < MIN_SIDEWAYS * depth:
            return None
        slid[:2, 3] += push[:2] / sideways * (depth**2 / sideways + cfg.nudge_margin * scale)
        if np.linalg.norm(slid[:2, 3] - goal[:2, 3]) > cfg.max_nudge * scale:
            return None
    return None
