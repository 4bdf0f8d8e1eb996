"""The action kinds of the task tree as skills that drive the env, built on the experts' primitives.

Each kind expands into steps (`steps_for`): a grasp is a step of its own with ScalingUp's grasp check
(the link held, touching nothing but the robot), so the executor retries it on its own before the
rest of the leaf runs; the other steps (placing, moving a joint, pressing) are judged by the leaf's
check. A step plans from the state it finds (poses measured now, samples drawn fresh from the
episode's streams), so a retry after a failure is a new attempt, not a replay. A step that cannot
find a grasp, a placement or a path raises `SkillFailed` before it moves.

- pick_place: grasp the object (ScalingUp's 6-DoF grasp sampler on the link's geometry: an approach
  against a sampled surface normal with a random yaw, an antipodal test, IK and collision filtering),
  lift it straight up by the pre-grasp distance, plan a path carrying it to above a point on the
  target's upward-facing surface, lower it, open, back up.
- open / close: grasp the part, move the hand with its joint (the state API's joint rule: a handle moves
  its drawer's slide or its lid's hinge) to the top or bottom of the range — along the axis by
  (limit - q) for a slide, about the axis through the anchor by (limit - q) for a hinge, stopping at
  the first pose the arm cannot reach — then open and back off.
- press: a push of the closed hand on the part's top along its slide, past the end of its travel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.geometry import RayCaster, upward_samples
from lerobot_juicer.datagen.experts.primitives.grasp import (
    canonical_order,
    feasible_grasps,
    grasp_candidates,
    tcp_rotation,
)
from lerobot_juicer.datagen.experts.primitives.motions import (
    JointMotion,
    joint_motion_segment,
    joint_motion_steps,
    project_reachable,
    smoothstep,
)
from lerobot_juicer.datagen.experts.primitives.planner import time_parametrize
from lerobot_juicer.datagen.experts.primitives.surface_placement import feasible_surface_placements
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.envs.state_api import ROBOT
from lerobot_juicer.explore.tree import ACTION_KINDS, Action
from lerobot_juicer.transforms import invert, make_pose, perpendicular, rotation_about

if TYPE_CHECKING:
    from lerobot_juicer.envs.state_api import EnvState
    from lerobot_juicer.explore.context import SkillContext

PRESS_TRIES = 8  # hand yaws tried about a press direction


class SkillFailed(RuntimeError):  # noqa: N818  (reads as a sentence: `except SkillFailed`)
    """A skill found nothing to do the step with (no grasp, placement or path), or lost its object."""


@dataclass(frozen=True)
class Grasped:
    """ScalingUp's grasp check (the gripper closed, the link touched only by the robot), and held between
    two of the robot's bodies: a link one finger merely rests on is not held."""

    link: str

    def __call__(self, init_state: EnvState, final_state: EnvState) -> bool:
        contacts = final_state.link(self.link).contacts
        if not final_state.gripper_closed or not contacts or any(c.other_object != ROBOT for c in contacts):
            return False
        return len({c.other_link for c in contacts}) >= 2


@dataclass(frozen=True)
class Step:
    """One part of a leaf's action; `check` set: retried on its own until it holds."""

    description: str
    run: Callable[[SkillContext], None]
    check: Callable[[EnvState, EnvState], bool] | None = None


SKILLS: dict[str, Callable[[Action], list[Step]]] = {}


def register_skill(kind: str):
    """Decorator: `expand(action) -> list[Step]` performs actions of `kind`."""
    if kind not in ACTION_KINDS:
        raise ValueError(f"unknown action kind {kind!r}; choose one of: {', '.join(ACTION_KINDS)}")

    def wrap(expand: Callable[[Action], list[Step]]) -> Callable[[Action], list[Step]]:
        SKILLS[kind] = expand
        return expand

    return wrap


def steps_for(action: Action) -> list[Step]:
    if action.kind not in SKILLS:
        raise ValueError(f"no skill for action kind {action.kind!r}; skills exist for: {', '.join(SKILLS)}")
    return SKILLS[action.kind](action)


# ---------------------------------------------------------------- the kinds
@register_skill("pick_place")
def _pick_place(action: Action) -> list[Step]:
    pick, place = action.args["pick"], action.args["place"]
    return [
        Step(f"grasp the {pick}", lambda ctx: grasp_link(ctx, pick, lift=True), Grasped(pick)),
        Step(f"place the {pick} on the {place}", lambda ctx: place_on_link(ctx, pick, place)),
    ]


@register_skill("grasp")
def _grasp(action: Action) -> list[Step]:
    link = action.args["link"]
    return [Step(f"grasp the {link}", lambda ctx: grasp_link(ctx, link, lift=True), Grasped(link))]


def _joint_steps(link: str, toward_max: bool, verb: str) -> list[Step]:
    return [
        Step(f"grasp the {link}", lambda ctx: grasp_link(ctx, link, lift=False), Grasped(link)),
        Step(f"{verb} the {link}", lambda ctx: move_joint(ctx, link, toward_max)),
    ]


@register_skill("open")
def _open(action: Action) -> list[Step]:
    return _joint_steps(action.args["link"], True, "open")


@register_skill("close")
def _close(action: Action) -> list[Step]:
    return _joint_steps(action.args["link"], False, "close")


@register_skill("press")
def _press(action: Action) -> list[Step]:
    link = action.args["link"]
    return [Step(f"press the {link}", lambda ctx: press_link(ctx, link))]


# ---------------------------------------------------------------- grasping
def grasp_link(ctx: SkillContext, link: str, lift: bool) -> None:
    """Grasp `link`: path to a sampled pre-grasp, straight approach, close, settle; with `lift`, back up
    vertically by the pre-grasp distance (a free object comes off its support)."""
    joint = ctx.state().joint(link)
    world_from_link = ctx.pose(link)
    ctx.checker.sync(ctx.env.data)
    tries = (False, True) if joint is not None else (False,)  # a part's handle: then the pinch settings
    for pinch in tries:
        cfg = ctx.grasp_config(articulated=joint is not None, pinch=pinch)
        candidates = _grasp_candidates(ctx, link, joint, world_from_link, cfg)
        feasible = feasible_grasps(
            candidates,
            world_from_link,
            ctx.ik,
            ctx.checker,
            ctx.seeds(),
            cfg,
            ctx.config.feasible_grasps,
            g_open=ctx.g_open,
        )
        if feasible:
            break
    else:
        raise SkillFailed(f"no reachable grasp of the {link} among {len(candidates)} candidates")
    q0 = ctx.q_now()[:-1]
    reason = ""
    for fg in feasible:
        try:
            transit = ctx.plan_free(q0, fg.q_pregrasp, ctx.g_open, CollisionQuery())
            approach = ctx.line_to(fg.grasp.tcp_target(world_from_link), q_from=fg.q_pregrasp)
            break
        except PlanningFailed as err:
            reason = str(err)
    else:
        raise SkillFailed(f"no path to a grasp of the {link}: {reason}")
    ctx.set_gripper(ctx.g_open)
    ctx.play(transit, ctx.g_open)
    ctx.play(approach, ctx.g_open)
    ctx.set_gripper(ctx.g_closed)
    ctx.hold(ctx.config.settle_seconds)
    if lift:
        up = ctx.tcp()
        up[2, 3] += cfg.pregrasp_distance
        ctx.play(ctx.line_to(up, truncate=True), ctx.g_closed)


def _grasp_candidates(ctx: SkillContext, link: str, joint, world_from_link: np.ndarray, cfg) -> list:
    rng = ctx.candidate_rng(link)
    candidates = grasp_candidates(RayCaster(ctx.mesh(link)), ctx.group(link), ctx.robot, rng, cfg)
    if ctx.config.canonical_grasps:
        finger = ctx.robot.gripper.finger_length
        candidates = canonical_order(
            candidates, world_from_link, ctx.tcp()[:3, :3], finger, ctx.config.canonical_centre_scale
        )
    if joint is not None and joint.kind == "revolute":
        # Pads squeezing along the hinge axis hold the part against turning by torsional friction only.
        axis = np.asarray(joint.axis) @ world_from_link[:3, :3]  # link frame
        limit = np.cos(ctx.config.hinge_closing_angle)
        candidates = [g for g in candidates if abs(g.part_from_tcp[:3, 0] @ axis) <= limit]
    return candidates


# ---------------------------------------------------------------- placing
def place_on_link(ctx: SkillContext, obj: str, target: str) -> None:
    """Carry the held `obj` to above an upward-facing point of `target`, lower it, let go, back up."""
    cfg = ctx.config
    root = ctx.object_root(obj)
    if root not in ctx.state().grasped:
        raise SkillFailed(f"the {root} is not held")
    world_from_obj = ctx.pose(root)
    held = HeldPart(ctx.group(root), invert(ctx.tcp()) @ world_from_obj)
    vertices = np.asarray(ctx.mesh(root).vertices)
    samples = upward_samples(
        ctx.mesh(target),
        ctx.pose(target),
        cfg.placement.candidates,
        ctx.rngs.place,
        cfg.placement.min_normal_z,
    )
    if not len(samples.points):
        raise SkillFailed(f"the {target} shows no upward-facing surface")
    gripper_q = float(ctx.q_now()[-1])  # the opening around the object, for the collision checks
    ctx.checker.sync(ctx.env.data)
    found = feasible_surface_placements(
        held,
        world_from_obj,
        vertices,
        samples.points,
        ctx.rngs.place,
        ctx.ik,
        ctx.checker,
        gripper_q,
        ctx.seeds(),
        cfg.placement,
        ctx.scale,
        cfg.feasible_placements,
    )
    if not found:
        raise SkillFailed(
            f"no reachable placement of the {root} on the {target} ({len(samples.points)} points)"
        )
    q0 = ctx.q_now()[:-1]
    reason = ""
    for pl in found:
        try:
            transit = ctx.plan_free(q0, pl.q_preplace, gripper_q, CollisionQuery(held))
            down = ctx.line_to(pl.tcp_place, q_from=pl.q_preplace)
            break
        except PlanningFailed as err:
            reason = str(err)
    else:
        raise SkillFailed(f"no path carrying the {root} to the {target}: {reason}")
    ctx.play(transit, ctx.g_closed)
    ctx.play(down, ctx.g_closed)
    ctx.set_gripper(ctx.g_open)
    ctx.play(ctx.line_to(pl.tcp_preplace, truncate=True), ctx.g_open)


# ---------------------------------------------------------------- articulated parts
def move_joint(ctx: SkillContext, link: str, toward_max: bool) -> None:
    """With `link` grasped, move the hand with the link's joint to one end of its range; open; back off."""
    joint = ctx.state().joint(link)
    if joint is None or joint.kind not in ("revolute", "prismatic"):
        raise SkillFailed(f"the {link} has no revolute or prismatic joint")
    amount = (joint.high if toward_max else joint.low) - joint.value
    if abs(amount) > 1e-3 * (joint.high - joint.low):
        motion = JointMotion(joint.kind, tuple(joint.axis), float(amount), tuple(joint.position))
        ctx.play(_joint_path(ctx, motion), ctx.g_closed)
        ctx.hold(ctx.config.settle_seconds)  # the servos catch up with the last pose before letting go
    release(ctx)


def _joint_path(ctx: SkillContext, motion: JointMotion) -> np.ndarray:
    """The reachable part of the motion: a hinge's with the hand turning along; when the arm covers less
    than `turn_share` of the arc that way (a 5-DoF wrist at its limit) and more with the hand kept as it
    is (the handle turning in the fingers), that one."""
    q_arm, tol = ctx.q_now()[:-1], ctx.config.placement.planar_tol
    best = joint_motion_segment(ctx.ik, q_arm, motion, ctx.line, truncate=True, planar_tol=tol)
    covered = _covered(ctx, q_arm, motion, len(best))
    if motion.kind == "revolute" and covered < ctx.config.turn_share:
        rolled = replace(motion, turn_hand=False)
        other = joint_motion_segment(ctx.ik, q_arm, rolled, ctx.line, truncate=True, planar_tol=tol)
        best = other if _covered(ctx, q_arm, rolled, len(other)) > covered else best
    return best


def _covered(ctx: SkillContext, q_arm: np.ndarray, motion: JointMotion, steps: int) -> float:
    """Share of a joint motion done after its first `steps` (eased) poses."""
    return (
        float(smoothstep(joint_motion_steps(ctx.ik.pose(q_arm), motion, ctx.line))[steps - 1])
        if steps
        else 0.0
    )


def release(ctx: SkillContext) -> None:
    """Open the hand and back it out along its approach."""
    ctx.set_gripper(ctx.g_open)
    back = ctx.tcp()
    back[:3, 3] -= back[:3, 2] * ctx.config.backoff * ctx.scale
    ctx.play(ctx.line_to(back, truncate=True), ctx.g_open)


def press_link(ctx: SkillContext, link: str) -> None:
    """Push `link` with the closed fingertips along its slide, from just above its top to beyond its
    travel's end, hold, and come back up."""
    cfg = ctx.config
    joint = ctx.state().joint(link)
    if joint is None or joint.kind != "prismatic":
        raise SkillFailed(f"the {link} has no prismatic joint to press along")
    direction = np.asarray(joint.axis, float) / np.linalg.norm(joint.axis)
    world = ctx.pose(link)
    vertices = np.asarray(ctx.mesh(link).vertices) @ world[:3, :3].T + world[:3, 3]
    centre = vertices.mean(axis=0)
    top = float(np.max(vertices @ -direction))
    contact = centre - direction * (top - float(centre @ -direction))
    touch = contact - direction * ctx.robot.gripper.tips_past_tcp  # the tcp when the tips touch
    start = touch - direction * cfg.press_clearance * ctx.scale
    depth = (joint.high - joint.value) * (1.0 + cfg.press_overshoot)
    ctx.checker.sync(ctx.env.data)
    plan = _press_plan(ctx, direction, start, touch + direction * depth, contact)
    if plan is None:
        raise SkillFailed(f"no reachable, collision-free press of the {link}")
    transit, press, q_start = plan
    ctx.set_gripper(ctx.g_closed)
    ctx.play(transit, ctx.g_closed)
    ctx.play(press, ctx.g_closed)
    ctx.hold(cfg.settle_seconds)
    ctx.play(ctx.line_to(ctx.ik.pose(q_start), truncate=True), ctx.g_closed)


def _press_plan(ctx: SkillContext, direction, start, end, pivot):
    """(path to the start pose, the press line, start joints) for the first random yaw that works."""
    for _ in range(PRESS_TRIES):
        closing = rotation_about(direction, ctx.rngs.motion.uniform(-np.pi, np.pi)) @ perpendicular(direction)
        pose = project_reachable(
            ctx.robot,
            make_pose(start, tcp_rotation(direction, closing)),
            pivot,
            ctx.config.placement.planar_tol,
        )
        if pose is None:
            continue
        q_start = ctx.ik.reach(pose, ctx.seeds())
        if q_start is None or not ctx.checker.is_valid(np.append(q_start, ctx.g_closed)):
            continue
        goal = make_pose(end + (pose[:3, 3] - start), pose[:3, :3])
        try:
            press = ctx.line_to(goal, q_from=q_start)
            transit = ctx.plan_free(ctx.q_now()[:-1], q_start, ctx.g_closed, CollisionQuery())
        except PlanningFailed:
            continue
        return transit, press, q_start
    return None


# ---------------------------------------------------------------- recovery
def recover(ctx: SkillContext) -> str:
    """ScalingUp's recovery between attempts: nothing when the robot touches nothing with its hand open;
    open the hand when it is closed on nothing; else open it, back straight up and go home (planned,
    or a straight joint move when no collision-free path exists). Returns what it did."""
    touching, closed = ctx.robot_contacts()
    if not touching:
        if closed:
            ctx.set_gripper(ctx.g_open)
            return "opened the gripper"
        return "none needed"
    ctx.set_gripper(ctx.g_open)
    up = ctx.tcp()
    up[2, 3] += ctx.config.backoff * ctx.scale
    ctx.play(ctx.line_to(up, truncate=True), ctx.g_open)
    q0, home = ctx.q_now()[:-1], ctx.home[:-1]
    try:
        path = ctx.plan_free(q0, home, ctx.g_open, CollisionQuery())
    except PlanningFailed:
        path = time_parametrize(np.stack([q0, home]), ctx.timing)
    ctx.play(path, ctx.g_open)
    return "backed off to the home pose"
