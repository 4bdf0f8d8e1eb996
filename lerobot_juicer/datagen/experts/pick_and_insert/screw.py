"""Phase 6, screw: a part its thread has caught is turned home from above, one twist per grasp.

What a person does with a table leg: grasp it across its top, turn the wrist as far as it goes while
following the thread down, let go, back off, turn the hand back and grasp again, until the thread is
seated. Each twist is planned when the previous one ends, from the thread's measured turn, and takes
the grasp (of `ScrewConfig.yaws` about the axis) whose wrist turns furthest in the driving direction:
a 5-DoF arm turns only with `wrist_roll`, so its twists are as long as that joint's room.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import CollisionQuery
from lerobot_juicer.datagen.experts.primitives.grasp import Grasp, end_grasps, feasible_grasps
from lerobot_juicer.datagen.experts.primitives.motions import (
    CartesianConfig,
    JointMotion,
    cartesian_segment,
    follow_poses,
    gripper_segment,
    hold,
    joint_motion_poses,
    joint_motion_segment,
    smoothstep,
    with_gripper,
)
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.envs.tasks.screw import SEAT_TOLERANCE
from lerobot_juicer.transforms import make_pose

if TYPE_CHECKING:
    from lerobot_juicer.datagen.experts.pick_and_insert.workspace import Workspace
    from lerobot_juicer.envs.tasks.screw import Thread


@dataclass(frozen=True)
class ScrewConfig:
    """How the expert turns a caught part home."""

    yaws: int = 12  # grasps tried about the part's axis, evenly spaced
    # m from the part's free end to the contact line, all tried: deep grasps keep a 5-DoF hand low enough
    # to point straight down (the SO-101 reaches 8 cm up over the socket, the Koch 7 cm), shallow ones keep
    # the fingertips off the socket once the part is nearly home.
    grasp_depths: tuple[float, ...] = (0.04, 0.03, 0.02, 0.012)
    max_twist: float = np.deg2rad(170.0)  # per grasp
    min_twist: float = np.deg2rad(15.0)  # a grasp that turns less than this is not taken
    overshoot: float = np.deg2rad(10.0)  # turned past seated, so the last twist ends home
    max_twists: int = 10
    max_reinserts: int = 1  # picks and inserts again of a part let go where the thread does not catch it
    sweep_step: float = np.deg2rad(15.0)  # rad between the IK solves that size a grasp's room to turn
    twist: CartesianConfig = CartesianConfig(linear_speed=0.03, angular_speed=1.2)
    # m between the fingertips and the part's free end once the open hand has backed off along the part's
    # axis, so that the next move cannot brush the part.
    tip_clearance: float = 0.01
    # Shares of the grasp's pre-grasp distance tried in turn: a 5-DoF arm pointing straight down over a
    # standing leg runs out of reach a few centimetres above it.
    pregrasp_shares: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1)


def caught_thread(ws: Workspace) -> tuple[Thread, float] | None:
    """The thread holding the assembly's child and the angle (rad) it still has to turn; None when no
    thread of the pair has caught it."""
    joins = ws.env.task_impl.threads.joining(ws.env.data, ws.assembly.child, ws.assembly.parent)
    return next(((thread, to_go) for thread, to_go in joins if to_go is not None), None)


def twist(ws: Workspace, thread: Thread, to_go: float) -> list[np.ndarray]:
    """One grasp-twist-release cycle from the arm's current pose.

    Raises:
        PlanningFailed: no grasp of the part's end is reachable or turns the wrist `min_twist`.
    """
    cfg, screw = ws.config, ws.config.screw
    ws.checker.sync(ws.env.data)
    part = thread.male
    world_from_part = ws.part_pose(part)
    inward_part = np.array([0.0, 0.0, thread.inward_sign])
    inward = world_from_part[:3, :3] @ inward_part
    candidates = [
        grasp
        for depth in screw.grasp_depths
        for grasp in end_grasps(ws.caster, part, inward_part, depth, ws.env.robot, cfg.grasp, screw.yaws)
    ]
    q0 = ws.q_now()
    grasp_cfg = replace(cfg.grasp, pregrasp_shares=screw.pregrasp_shares)
    feasible = feasible_grasps(
        candidates, world_from_part, ws.ik, ws.checker, [q0[:-1]], grasp_cfg, len(candidates), ws.g_open
    )

    def helix(angle: float) -> JointMotion:
        """The hand's turn by `angle` about the part's axis, following its thread in."""
        return JointMotion(
            "revolute", tuple(inward), angle, tuple(world_from_part[:3, 3]), lead=thread.pitch / (2 * np.pi)
        )

    amount = min(to_go + screw.overshoot, screw.max_twist)
    # Each grasp's room to turn, from a coarse IK sweep; the finest plan is made for the roomiest first.
    room = [(_room(ws, fg.q_grasp, helix(amount)), k) for k, fg in enumerate(feasible)]
    for angle, k in sorted(room, reverse=True):
        if angle < screw.min_twist:
            break
        best = feasible[k]
        try:
            turning = joint_motion_segment(ws.ik, best.q_grasp, helix(angle), screw.twist)
            break
        except PlanningFailed:
            continue
    else:
        raise PlanningFailed(
            f"no grasp of {part!r}'s end turns it {np.rad2deg(screw.min_twist):.0f}°: "
            f"{len(candidates)} grasps, {len(feasible)} reachable"
        )
    target = best.grasp.tcp_target(world_from_part)
    approach = cartesian_segment(ws.ik, best.q_pregrasp, target, cfg.approach)
    q_end = turning[-1]
    leave = _back_off(ws, q_end, inward, _clearing_distance(ws, inward_part, best.grasp), best.grasp.width)
    return [
        ws.free_move(q0[:-1], best.q_pregrasp, ws.g_open, CollisionQuery()),
        with_gripper(approach, ws.g_open),
        hold(np.append(approach[-1], ws.g_open), cfg.settle_steps),
        gripper_segment(approach[-1], ws.g_open, ws.g_closed, cfg.gripper_steps),
        hold(np.append(approach[-1], ws.g_closed), cfg.settle_steps),
        with_gripper(turning, ws.g_closed),
        gripper_segment(q_end, ws.g_closed, ws.g_open, cfg.gripper_steps),
        with_gripper(leave, ws.g_open),
    ]


def _clearing_distance(ws: Workspace, inward_part: np.ndarray, grasp: Grasp) -> float:
    """How far (m) the open hand backs off along the part's axis until its fingertips are
    `ScrewConfig.tip_clearance` past the part's free end: the grasp's tcp depth below that end plus the
    fingertips' reach past the tcp. The hand turned with the part, so the depth is the grasp's own."""
    free_end = float(np.min(ws.vertices @ inward_part))
    tcp_depth = float(grasp.part_from_tcp[:3, 3] @ inward_part) - free_end
    return tcp_depth + ws.env.robot.gripper.tips_past_tcp + ws.config.screw.tip_clearance


def _back_off(
    ws: Workspace, q_end: np.ndarray, inward: np.ndarray, distance: float, width: float
) -> np.ndarray:
    """The open hand's way off a part it has turned: `distance` back along the part's axis (world
    `inward`) or as far as the arm gets; where that leaves the fingertips beside the part's end (a 5-DoF
    arm pointing straight down runs out of reach a few centimetres up), it slides out sideways between its
    open jaws, along the jaw normal, until they are clear of the part's `width` there."""
    cfg = ws.config
    tcp_end = ws.ik.pose(q_end)
    up = make_pose(tcp_end[:3, 3] - inward * distance, tcp_end[:3, :3])
    rise = cartesian_segment(ws.ik, q_end, up, cfg.approach, start=tcp_end, truncate=True)  # may be empty
    q_top = rise[-1] if len(rise) else q_end
    top = ws.ik.pose(q_top)
    if float((tcp_end[:3, 3] - top[:3, 3]) @ inward) >= distance - 1e-3:
        return rise
    normal = top[:3, 1]  # tcp y: across the jaws' faces, the open side between them
    out = width / 2 + ws.env.robot.gripper.finger_width / 2 + cfg.screw.tip_clearance
    slides = [
        cartesian_segment(
            ws.ik,
            q_top,
            make_pose(top[:3, 3] + sign * out * normal, top[:3, :3]),
            cfg.approach,
            start=top,
            truncate=True,
        )
        for sign in (1.0, -1.0)
    ]

    def reach(seg: np.ndarray) -> float:
        return float(np.linalg.norm(ws.ik.pose(seg[-1])[:3, 3] - top[:3, 3])) if len(seg) else 0.0

    return np.concatenate([rise, max(slides, key=reach)])  # segments start after their first pose


def _room(ws: Workspace, q_grasp: np.ndarray, motion: JointMotion) -> float:
    """How far (rad) the arm follows `motion` from `q_grasp`, swept every `ScrewConfig.sweep_step`."""
    step = ws.config.screw.sweep_step
    n = max(2, int(np.ceil(abs(motion.amount) / step)))
    coarse = replace(ws.config.screw.twist, max_joint_step=2.0 * step)
    fractions = smoothstep(n)
    reached = follow_poses(
        ws.ik, q_grasp, joint_motion_poses(ws.ik.pose(q_grasp), motion, n), coarse, truncate=True
    )
    return float(abs(motion.amount) * fractions[len(reached) - 1]) if len(reached) else 0.0


def done(to_go: float) -> bool:
    return to_go <= 0.5 * SEAT_TOLERANCE
