"""Grasp candidates from a part's surface: approach against a sampled normal, random yaw about the
approach, an antipodal test along the closing direction, then IK and collision filtering.

Candidates are drawn in the part's frame (so they are reusable while the part moves), shuffled by
the seeded generator (diverse across seeds, reproducible under one) and checked lazily, because an
IK solve costs far more than the geometric tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import FINGERS, CollisionChecker, CollisionQuery
from lerobot_juicer.datagen.experts.primitives.geometry import RayCaster, sample_surface, section_radius
from lerobot_juicer.datagen.experts.primitives.motions import out_of_reach, project_reachable
from lerobot_juicer.envs.ik import EndEffectorIK
from lerobot_juicer.envs.robots import GripperKind, RobotSpec
from lerobot_juicer.transforms import invert, make_pose, perpendicular, rotation_about, rotation_angle

if TYPE_CHECKING:
    import trimesh

# Gripper commands in real units (0–100): open wide enough for the parts, closed squeezes.
GRIPPER_OPEN: dict[GripperKind, float] = {GripperKind.JAW: 60.0, GripperKind.PARALLEL: 50.0}
GRIPPER_CLOSED = 0.0


@dataclass(frozen=True)
class GraspConfig:
    """How grasp candidates are drawn and what makes one acceptable."""

    n_points: int = 800
    yaws_per_point: int = 4
    max_tilt: float = np.deg2rad(35.0)  # approach tilt about the closing axis, away from −normal
    antipodal_cos: float = np.cos(np.deg2rad(15.0))  # contact normals vs the closing direction
    depth: tuple[float, float] = (0.25, 0.5)  # contact line depth, fraction of the thickness along approach
    max_depth: float = 0.02  # m
    tcp_setback: tuple[float, float] = (0.0, 0.35)  # tcp behind the contact line, × finger length
    max_width: float = 0.035  # m between the contacts
    jaw_clearance: float = 5e-4  # m left between the fixed jaw and the part before closing
    # m the open fingers may overlap the part at the grasp pose: resting on it, not pushed into it (a
    # finger inside a lying round part shoves it away as the hand comes down).
    touch_depth: float = 1e-3
    pregrasp_distance: float = 0.05  # m back along the approach
    # Shares of `pregrasp_distance` tried in turn where the arm cannot back off that far (a handle near
    # a 5-DoF arm's base has room for a short approach only); the first the arm reaches is kept.
    pregrasp_shares: tuple[float, ...] = (1.0,)
    max_from_down: float = np.deg2rad(60.0)  # approach vs world −z: hands come from above the table
    planar_tol: float = np.deg2rad(10.0)  # 5-DoF arms: largest turn into the arm's vertical plane
    # The part's geom the jaws take it by (a finial, a knob): candidates start on its surface only, and
    # are tested against the whole part. None: anywhere on the part.
    handle: str | None = None


@dataclass(frozen=True)
class Grasp:
    """A grasp in the part's frame; `tcp_from_part` is what the hand carries, the inverse is the target."""

    part: str
    part_from_tcp: np.ndarray
    width: float  # m between the two contacts
    setback: float  # m from the tcp to the contact line along the approach
    contact: np.ndarray  # midpoint between the contacts, part frame

    @property
    def tcp_from_part(self) -> np.ndarray:
        return invert(self.part_from_tcp)

    def tcp_target(self, world_from_part: np.ndarray) -> np.ndarray:
        return world_from_part @ self.part_from_tcp

    def pregrasp(self, world_from_part: np.ndarray, distance: float) -> np.ndarray:
        """The grasp pose backed off along its approach (tcp z axis)."""
        target = self.tcp_target(world_from_part)
        return make_pose(target[:3, 3] - target[:3, 2] * distance, target[:3, :3])


def tcp_rotation(approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """The tcp frame: x = closing, y = approach × closing (the jaw normal), z = approach."""
    return np.column_stack([closing, np.cross(approach, closing), approach])


def grasp_candidates(
    mesh_caster: RayCaster,
    part: str,
    robot: RobotSpec,
    rng: np.random.Generator,
    cfg: GraspConfig,
    surface: trimesh.Trimesh | None = None,
) -> list[Grasp]:
    """Geometrically sound grasps (antipodal, narrow enough), in random order, from points on `surface`
    (a handle of the part, its frame) or anywhere on the part."""
    samples = sample_surface(mesh_caster.mesh if surface is None else surface, cfg.n_points, rng)
    g = robot.gripper
    reps = cfg.yaws_per_point
    points = np.repeat(samples.points, reps, axis=0)
    normals = np.repeat(samples.normals, reps, axis=0)
    n = len(points)
    yaw = rng.uniform(0.0, 2 * np.pi, n)
    tilt = rng.uniform(-cfg.max_tilt, cfg.max_tilt, n)
    depth_frac = rng.uniform(*cfg.depth, n)
    setback = rng.uniform(*cfg.tcp_setback, n) * g.finger_length
    closing = np.empty((n, 3))
    approach = np.empty((n, 3))
    for i in range(n):
        a0 = -normals[i]
        closing[i] = rotation_about(a0, yaw[i]) @ perpendicular(a0)
        approach[i] = rotation_about(closing[i], tilt[i]) @ a0
    # Thickness along the approach from the surface point, then the contact line inside the part.
    thickness, _ = mesh_caster.first_hits(points + approach * 1e-5, approach)
    depth = np.minimum(depth_frac * thickness, cfg.max_depth)
    centre = points + approach * depth[:, None]
    d_pos, n_pos = mesh_caster.first_hits(centre, closing)
    d_neg, n_neg = mesh_caster.first_hits(centre, -closing)
    ok = np.isfinite(thickness) & np.isfinite(d_pos) & np.isfinite(d_neg)
    ok &= np.einsum("ij,ij->i", n_pos, closing) >= cfg.antipodal_cos
    ok &= np.einsum("ij,ij->i", n_neg, -closing) >= cfg.antipodal_cos
    width = d_pos + d_neg
    ok &= width <= cfg.max_width
    ok[ok] &= _outermost(mesh_caster, centre[ok], closing[ok], d_pos[ok], d_neg[ok])
    out = []
    for i in rng.permutation(np.flatnonzero(ok)):
        mid = centre[i] + closing[i] * (d_pos[i] - d_neg[i]) / 2
        out.append(
            _grasp_at(part, mid, approach[i], closing[i], float(width[i]), float(setback[i]), robot, cfg)
        )
    return out


# m outside each contact, along the closing line, that must be free of the part: the jaw comes from there.
JAW_ROOM = 0.01


def _outermost(
    caster: RayCaster, centre: np.ndarray, closing: np.ndarray, d_pos: np.ndarray, d_neg: np.ndarray
) -> np.ndarray:
    """Whether both contacts are faces a jaw can reach from outside: cast back from `JAW_ROOM` beyond each
    contact, from a point outside the part, the first hit is the contact itself. A part built of
    overlapping primitives has inner faces (a box's end against the body it stands on) that the contact
    rays from inside the part can find."""
    ok = np.ones(len(centre), bool)
    for sign, d in ((1.0, d_pos), (-1.0, d_neg)):
        start = centre + closing * (sign * (d + JAW_ROOM))[:, None]
        back, _ = caster.first_hits(start, -sign * closing)
        ok &= (np.abs(back - JAW_ROOM) <= 1e-4) & ~caster.inside(start)
    return ok


def _grasp_at(
    part: str,
    mid: np.ndarray,
    approach: np.ndarray,
    closing: np.ndarray,
    width: float,
    setback: float,
    robot: RobotSpec,
    cfg: GraspConfig,
) -> Grasp:
    """The grasp whose contacts, `width` apart along `closing`, are centred at `mid` (part frame)."""
    tcp = mid - approach * setback
    if robot.gripper.kind is GripperKind.JAW:  # the fixed jaw (−closing side) must meet the part's face
        tcp = tcp - closing * (width / 2 + cfg.jaw_clearance - robot.gripper.closed_gap / 2)
    return Grasp(part, make_pose(tcp, tcp_rotation(approach, closing)), width, setback, mid)


def end_grasps(
    mesh_caster: RayCaster,
    part: str,
    inward: np.ndarray,
    depth: float,
    robot: RobotSpec,
    cfg: GraspConfig,
    yaws: int,
) -> list[Grasp]:
    """Grasps of a round part from the end opposite `inward` (its axis, part frame, pointing away from
    that end), approaching along `inward`, across the diameter there, one per yaw about the axis; none
    where the contact line is past the part's other end or the part is wider there than `cfg.max_width`.

    The contact line lies `depth` (m) below the end, the tcp the middle of `cfg.tcp_setback` behind it:
    the grasp a person takes to turn a leg caught by its thread, fingers on its top, clear of the hole.
    """
    inward = np.asarray(inward, float) / np.linalg.norm(inward)
    height = float(np.min(np.asarray(mesh_caster.mesh.vertices) @ inward)) + depth
    radius = section_radius(mesh_caster.mesh, inward, height)
    if radius is None or 2 * radius > cfg.max_width:
        return []
    mid = inward * height
    setback = float(np.mean(cfg.tcp_setback)) * robot.gripper.finger_length
    base = perpendicular(inward)
    return [
        _grasp_at(part, mid, inward, rotation_about(inward, yaw) @ base, 2 * radius, setback, robot, cfg)
        for yaw in np.linspace(0.0, 2 * np.pi, yaws, endpoint=False)
    ]


def spun_into_arm_plane(candidates: list[Grasp], world_from_part: np.ndarray) -> list[Grasp]:
    """Grasps of a round part turned about its axis until the approach lies in a 5-DoF arm's plane.

    A 5-DoF arm holds only approaches in the vertical plane through its base and the hand, so nearly
    every sampled grasp of a lying leg is out of reach. A round part looks the same turned about its
    own axis (the part's z axis through its origin), so each grasp can be turned to the two angles that
    put its approach in that plane, both kept, the more downward first; grasps that no turn brings there
    are dropped. For a standing part the two lean the same amount, one away from the arm's base and one
    towards it, and which of them the arm reaches can differ between the pick and the place.
    """
    if not candidates:
        return []
    centre = world_from_part[:3, 3]
    radial = np.array([centre[0], centre[1], 0.0]) / max(np.hypot(centre[0], centre[1]), 1e-9)
    u = world_from_part[:3, :3].T @ np.cross([0.0, 0.0, 1.0], radial)  # the plane's normal, part frame
    a = np.array([g.part_from_tcp[:3, 2] for g in candidates])  # approaches, part frame
    # u · Rz(psi) a = A cos(psi) + B sin(psi) + C
    big_a = u[0] * a[:, 0] + u[1] * a[:, 1]
    big_b = u[1] * a[:, 0] - u[0] * a[:, 1]
    big_c = u[2] * a[:, 2]
    amplitude = np.hypot(big_a, big_b)
    out = []
    for i in np.flatnonzero(amplitude > np.abs(big_c) + 1e-9):
        base, half = np.arctan2(big_b[i], big_a[i]), np.arccos(-big_c[i] / amplitude[i])
        turns = [make_pose(np.zeros(3), rotation_about([0, 0, 1], base + sign * half)) for sign in (1, -1)]
        turns.sort(key=lambda t: (world_from_part[:3, :3] @ t[:3, :3] @ a[i])[2])
        g = candidates[i]
        for turn in turns:
            out.append(replace(g, part_from_tcp=turn @ g.part_from_tcp, contact=turn[:3, :3] @ g.contact))
    return out


# m the fingertips stay above the surface a part rests on when a grasp is set back to clear it.
SUPPORT_MARGIN = 0.002


def clear_of_support(
    candidates: list[Grasp], world_from_part: np.ndarray, robot: RobotSpec, cfg: GraspConfig, support_z: float
) -> list[Grasp]:
    """The candidates with the tcp set back along the approach, where needed, until the fingers' lowest
    corner stops `SUPPORT_MARGIN` above `support_z` (the top of what the part rests on); candidates that
    would need more setback than `cfg.tcp_setback` allows, or that approach from below the horizontal,
    are dropped.

    A hand with long fingers reaches well past its tcp: over a thin lying part the contacts must sit
    near the part's axis, a few mm up, and most sampled setbacks put the fingertips into the table.
    """
    g = robot.gripper
    rot, origin = world_from_part[:3, :3], world_from_part[:3, 3]
    max_setback = cfg.tcp_setback[1] * g.finger_length
    out = []
    for grasp in candidates:
        closing, normal, approach = grasp.part_from_tcp[:3, :3].T
        down = -(rot @ approach)[2]
        if down <= 0.0:
            continue
        # The fingers' lowest corner below the contact line's height, apart from the setback's share.
        corner = abs((rot @ normal)[2]) * g.finger_width / 2 + abs((rot @ closing)[2]) * (
            grasp.width / 2 + g.finger_thickness
        )
        height = (rot @ grasp.contact + origin)[2] - support_z - SUPPORT_MARGIN - corner
        needed = g.tips_past_tcp - height / down
        if needed <= grasp.setback:
            out.append(grasp)
        elif needed <= max_setback:
            out.append(
                _grasp_at(grasp.part, grasp.contact, approach, closing, grasp.width, needed, robot, cfg)
            )
    return out


def canonical_order(
    candidates: list[Grasp],
    world_from_part: np.ndarray,
    reference: np.ndarray,
    finger_length: float,
    centre_scale: float = 0.002,
) -> list[Grasp]:
    """Candidates sorted the way a person would choose: straight down, turned least from `reference`.

    A demonstrator grasps the same part the same way every time; sampled grasps differ in tilt, yaw and
    depth from one episode to the next, and a policy learning from ten demonstrations pays for every such
    mode. The cost is the rotation (rad) from the top-down pose nearest to `reference` (the hand's
    current tcp rotation), plus the setback from the finger's middle, plus 1 per `centre_scale` (m) that
    the contact lies from the candidates' mean contact, so the hand also meets the part at the same place
    (2 mm: a small part is taken at its middle before anything else).
    """
    if not candidates:
        return []
    centre = np.mean([g.contact for g in candidates], axis=0)
    ref_x = reference[:, 0] - reference[2, 0] * np.array([0.0, 0.0, 1.0])
    ref_x = ref_x / (np.linalg.norm(ref_x) or 1.0)
    down = np.array([0.0, 0.0, -1.0])
    ref = tcp_rotation(down, ref_x if np.linalg.norm(ref_x) > 0.5 else np.array([0.0, 1.0, 0.0]))

    def cost(grasp: Grasp) -> float:
        rot = (world_from_part @ grasp.part_from_tcp)[:3, :3]
        angle = rotation_angle(ref, rot)
        off_centre = np.linalg.norm(grasp.contact - centre) / centre_scale
        return float(angle + abs(grasp.setback / finger_length - 0.25) + off_centre)

    return sorted(candidates, key=cost)


def gripper_opening(robot: RobotSpec, real: float) -> float:
    """The gripper command in sim units for a real-unit command (0 closed … 100 open)."""
    q = np.zeros(len(robot.motor_names))
    q[-1] = real
    return float(robot.to_sim(q)[-1])


def open_gap(robot: RobotSpec, real: float) -> float:
    """Distance (m) between the finger pads at the tcp for a real-unit gripper command: the widest part
    the open gripper straddles. A jaw swings about its root, so its gap at the tcp grows with the sine of
    its angle, up to a right angle."""
    g = robot.gripper
    q = gripper_opening(robot, real)
    if g.kind is GripperKind.PARALLEL:
        return g.closed_gap + 2.0 * q
    return g.closed_gap + g.tcp_from_roots * float(np.sin(np.clip(q, 0.0, np.pi / 2)))


@dataclass(frozen=True)
class FeasibleGrasp:
    """A grasp with the arm configurations that realise it in the current scene."""

    grasp: Grasp
    q_grasp: np.ndarray  # arm joints, sim units
    q_pregrasp: np.ndarray


def feasible_grasps(
    candidates: list[Grasp],
    world_from_part: np.ndarray,
    ik: EndEffectorIK,
    checker: CollisionChecker,
    seeds: list[np.ndarray],
    cfg: GraspConfig,
    limit: int,
    g_open: float | None = None,
) -> list[FeasibleGrasp]:
    """The first `limit` candidates that IK reaches (grasp and pre-grasp) without collisions.

    At the grasp pose the open fingers may touch the part (the fixed jaw rests against it), up to
    `cfg.touch_depth`; at the pre-grasp pose nothing may touch. `g_open` is the opening (sim units) the
    hand approaches with, default `GRIPPER_OPEN`'s.
    """
    if g_open is None:
        g_open = gripper_opening(ik.robot, GRIPPER_OPEN[ik.robot.gripper.kind])
    out = []
    for grasp in candidates:
        if -grasp.tcp_target(world_from_part)[2, 2] < np.cos(cfg.max_from_down):
            continue  # hands come from above the table
        pivot = world_from_part[:3, :3] @ grasp.contact + world_from_part[:3, 3]
        if out_of_reach(ik.robot, pivot):
            continue
        target = project_reachable(ik.robot, grasp.tcp_target(world_from_part), pivot, cfg.planar_tol)
        if target is None:
            continue
        grasp = replace(grasp, part_from_tcp=invert(world_from_part) @ target)
        q_pre = _reach_pregrasp(grasp, world_from_part, ik, checker, seeds, cfg, g_open)
        if q_pre is None:
            continue
        q_grasp = ik.reach(grasp.tcp_target(world_from_part), [q_pre])
        if q_grasp is None:
            continue
        touching = CollisionQuery.allowing(None, (FINGERS, grasp.part), touch_depth=cfg.touch_depth)
        if not checker.is_valid(np.append(q_grasp, g_open), touching):
            continue
        out.append(FeasibleGrasp(grasp, q_grasp, q_pre))
        if len(out) >= limit:
            break
    return out


def _reach_pregrasp(grasp, world_from_part, ik, checker, seeds, cfg: GraspConfig, g_open: float):
    """Arm joints at the first collision-free pre-grasp the arm reaches, backing off by each of
    `cfg.pregrasp_shares` of the pre-grasp distance in turn; None when none is."""
    for share in cfg.pregrasp_shares:
        q_pre = ik.reach(grasp.pregrasp(world_from_part, share * cfg.pregrasp_distance), seeds)
        if q_pre is not None and checker.is_valid(np.append(q_pre, g_open)):
            return q_pre
    return None
