"""Motion primitives below the planner: straight Cartesian segments (through the env's IK,
`lerobot_juicer.envs.ik`), gripper segments, and rotating/translating a grasped handle about a joint axis.

Everything returns joint waypoints in sim units at the control rate, so an expert composes an
episode by concatenating segments. Cartesian moves are where contact happens (the last centimetres
of an approach, an insertion, a drawer pull), and there a straight, slow line is what a human
demonstrator would do and what the policy should learn.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.envs.ik import EndEffectorIK
from lerobot_juicer.envs.robots import RobotSpec
from lerobot_juicer.transforms import (
    interpolate_poses,
    make_pose,
    pose_distance,
    rotation_about,
)


def project_reachable(
    robot: RobotSpec, pose: np.ndarray, pivot: np.ndarray, max_angle: float
) -> np.ndarray | None:
    """The nearest tcp pose a 5-DoF arm can hold exactly, rotating about `pivot`; None if too far.

    The 5-DoF arms here are a pan joint, parallel pitch joints and a roll about the approach, so the
    approach must lie in the vertical plane through the base axis and the tcp. Asking the IK for an
    orientation just outside that plane makes it trade centimetres of position for a degree, so
    targets are first turned into the plane (about a point that should stay put, e.g. the grasp
    contact). Arms with 6+ joints get the pose back unchanged.
    """
    if len(robot.joints) >= 6:
        return pose
    pos = pose[:3, 3]
    for _ in range(2):  # the plane depends on the position, which the rotation moves a little
        approach = pose[:3, 2]
        radial = np.array([pos[0], pos[1], 0.0])
        lateral = np.cross([0.0, 0.0, 1.0], radial / max(np.linalg.norm(radial), 1e-9))
        in_plane = approach - lateral * (approach @ lateral)
        if np.linalg.norm(in_plane) < 1e-6:
            return None
        in_plane /= np.linalg.norm(in_plane)
        angle = float(np.arccos(np.clip(approach @ in_plane, -1.0, 1.0)))
        if angle > max_angle:
            return None
        axis = np.cross(approach, in_plane)
        if np.linalg.norm(axis) > 1e-12:
            rot = rotation_about(axis, angle)
            pose = make_pose(pivot + rot @ (pose[:3, 3] - pivot), rot @ pose[:3, :3])
        pos = pose[:3, 3]
    return pose


def out_of_reach(robot: RobotSpec, position: np.ndarray) -> bool:
    """Whether a tcp position is certainly beyond the arm: further from the shoulder's circle than the
    sum of the link lengths (`RobotSpec.reach`). A cheap test before an IK solve that cannot succeed."""
    shoulder = np.asarray(robot.joints[1].anchor, float)
    offset = float(np.hypot(shoulder[0], shoulder[1]))  # the shoulder turns with the base joint
    return float(np.linalg.norm(np.asarray(position) - [0.0, 0.0, shoulder[2]])) > robot.reach + offset


@dataclass(frozen=True)
class CartesianConfig:
    """Pace of straight-line moves; the control rate matches the env's."""

    fps: float = 30.0
    linear_speed: float = 0.05  # m/s
    angular_speed: float = 0.8  # rad/s
    max_joint_step: float = 0.15  # rad per control step; more means the IK jumped branches


def follow_poses(
    ik: EndEffectorIK,
    q_start: np.ndarray,
    poses: list[np.ndarray],
    cfg: CartesianConfig,
    truncate: bool = False,
) -> np.ndarray:
    """Arm joints tracking a dense pose sequence, each IK seeded by the previous answer; with
    `truncate`, the joints up to the first pose that fails (possibly none) instead of an error.

    Raises:
        PlanningFailed: a pose is unreachable or the IK solution jumps (a different arm branch).
    """
    out, q = [], np.asarray(q_start, float)
    for k, pose in enumerate(poses):
        nxt = ik.reach(pose, [q])
        if nxt is None:
            if truncate:
                break
            raise PlanningFailed(f"Cartesian segment unreachable at step {k}/{len(poses)}")
        if np.max(np.abs(nxt - q)) > cfg.max_joint_step:
            if truncate:
                break
            raise PlanningFailed(f"Cartesian segment jumps {np.max(np.abs(nxt - q)):.2f} rad at step {k}")
        out.append(nxt)
        q = nxt
    return np.array(out).reshape(-1, ik.n_arm)


def smoothstep(n: int) -> np.ndarray:
    """n fractions in (0, 1] easing in and out, so a segment starts and ends at rest."""
    x = np.arange(1, n + 1) / n
    return x * x * (3.0 - 2.0 * x)


def segment_steps(start: np.ndarray, goal: np.ndarray, cfg: CartesianConfig) -> int:
    dp, dr = pose_distance(start, goal)
    # The eased profile peaks at 1.5× the mean speed: stretch the duration to stay under the limit.
    duration = 1.5 * max(dp / cfg.linear_speed, dr / cfg.angular_speed)
    return max(2, int(np.ceil(duration * cfg.fps)))


def cartesian_segment(
    ik: EndEffectorIK,
    q_start: np.ndarray,
    goal: np.ndarray,
    cfg: CartesianConfig,
    start: np.ndarray | None = None,
    truncate: bool = False,
) -> np.ndarray:
    """Joints along the straight line from the tcp pose at `q_start` (or `start`) to `goal`
    (`truncate`: as far along it as the arm gets, see `follow_poses`)."""
    start = ik.pose(q_start) if start is None else start
    fractions = smoothstep(segment_steps(start, goal, cfg))
    return follow_poses(ik, q_start, interpolate_poses(start, goal, fractions), cfg, truncate)


# ---------------------------------------------------------------- articulated motions
@dataclass(frozen=True)
class JointMotion:
    """Moving a grasped handle with an articulated part: about (revolute) or along (prismatic) an axis.

    `amount` is an angle in rad (revolute) or a distance in m (prismatic); `origin` is a point on the
    axis (ignored for prismatic joints). World frame throughout.
    """

    kind: str  # "revolute" | "prismatic"
    axis: tuple[float, float, float]
    amount: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Revolute only: the hand turns with the part (a rigid grasp), or keeps its orientation while its
    # position follows the arc (a handle rolling in the fingers, what ScalingUp's 6-DoF mode does).
    turn_hand: bool = True
    # Revolute only: m advanced along the axis per rad turned (a screw thread: pitch / 2π).
    lead: float = 0.0


def revolute_poses(start: np.ndarray, motion: JointMotion, fractions: np.ndarray) -> list[np.ndarray]:
    """The grasp pose carried about the axis: position on an arc, rotation turning with it (or not)."""
    origin = np.asarray(motion.origin, float)
    axis = np.asarray(motion.axis, float) / np.linalg.norm(motion.axis)
    out = []
    for f in fractions:
        rot = rotation_about(axis, f * motion.amount)
        hand = rot @ start[:3, :3] if motion.turn_hand else start[:3, :3]
        advance = axis * (motion.lead * f * motion.amount)
        out.append(make_pose(origin + rot @ (start[:3, 3] - origin) + advance, hand))
    return out


def prismatic_poses(start: np.ndarray, motion: JointMotion, fractions: np.ndarray) -> list[np.ndarray]:
    """The grasp pose translated along the axis, orientation unchanged."""
    axis = np.asarray(motion.axis, float) / np.linalg.norm(motion.axis)
    return [make_pose(start[:3, 3] + f * motion.amount * axis, start[:3, :3]) for f in fractions]


JOINT_MOTIONS: dict[str, Callable[[np.ndarray, JointMotion, np.ndarray], list[np.ndarray]]] = {
    "revolute": revolute_poses,
    "prismatic": prismatic_poses,
}


def joint_motion_poses(start: np.ndarray, motion: JointMotion, n: int) -> list[np.ndarray]:
    """`n` eased tcp poses moving a handle grasped at `start` through `motion`."""
    if motion.kind not in JOINT_MOTIONS:
        raise ValueError(f"unknown joint motion {motion.kind!r}; choose one of: {', '.join(JOINT_MOTIONS)}")
    return JOINT_MOTIONS[motion.kind](start, motion, smoothstep(n))


def joint_motion_steps(start: np.ndarray, motion: JointMotion, cfg: CartesianConfig) -> int:
    """Control steps for `motion` from the tcp pose `start`, paced like Cartesian segments."""
    end = joint_motion_poses(start, motion, 1)[-1]
    arc = abs(motion.amount) * (
        np.linalg.norm(np.cross(np.asarray(motion.axis, float), start[:3, 3] - np.asarray(motion.origin)))
        if motion.kind == "revolute"
        else 1.0
    )
    dp, dr = pose_distance(start, end)
    duration = 1.5 * max(max(arc, dp) / cfg.linear_speed, dr / cfg.angular_speed)
    return max(2, int(np.ceil(duration * cfg.fps)))


def in_arm_plane(robot: RobotSpec, poses: list[np.ndarray], max_angle: float) -> list[np.ndarray]:
    """Each pose turned about its own position into a 5-DoF arm's plane (`project_reachable`), up to
    the first that is too far out of it; arms with 6+ joints get the poses back."""
    out = []
    for pose in poses:
        turned = project_reachable(robot, pose, pose[:3, 3], max_angle)
        if turned is None:
            break
        out.append(turned)
    return out


def joint_motion_segment(
    ik: EndEffectorIK,
    q_start: np.ndarray,
    motion: JointMotion,
    cfg: CartesianConfig,
    truncate: bool = False,
    planar_tol: float | None = None,
) -> np.ndarray:
    """Arm joints that turn/slide a grasped handle through `motion`, paced like Cartesian segments
    (`truncate`: up to the first unreachable pose, as ScalingUp's joint actions stop there;
    `planar_tol`: each pose first turned into a 5-DoF arm's plane, see `in_arm_plane`)."""
    start = ik.pose(q_start)
    poses = joint_motion_poses(start, motion, joint_motion_steps(start, motion, cfg))
    if planar_tol is not None:
        kept = in_arm_plane(ik.robot, poses, planar_tol)
        if len(kept) < len(poses) and not truncate:
            raise PlanningFailed(f"joint motion leaves the arm's plane at step {len(kept)}/{len(poses)}")
        poses = kept
    return follow_poses(ik, q_start, poses, cfg, truncate)


# ---------------------------------------------------------------- gripper and timing
def with_gripper(arm: np.ndarray, gripper: float | np.ndarray) -> np.ndarray:
    """Append the gripper column (sim units) to arm waypoints."""
    arm = np.atleast_2d(arm)
    g = np.broadcast_to(np.asarray(gripper, float), (len(arm),))
    return np.column_stack([arm, g])


def gripper_segment(q_arm: np.ndarray, g_from: float, g_to: float, steps: int) -> np.ndarray:
    """Hold the arm still and move the gripper target, eased, over `steps` control steps."""
    g = g_from + (g_to - g_from) * smoothstep(steps)
    return with_gripper(np.repeat(np.atleast_2d(q_arm), steps, axis=0), g)


def hold(q: np.ndarray, steps: int) -> np.ndarray:
    """Repeat a full motor target: lets the servos settle before contact-critical steps."""
    return np.repeat(np.atleast_2d(q), steps, axis=0)
