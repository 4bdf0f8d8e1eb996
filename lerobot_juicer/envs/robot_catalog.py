"""The built-in arms, written from published kinematics so that everything works offline.

Zero pose convention for the low-cost arms: LeRobot's calibration puts 0° at the middle of each joint's
range, which on the SO arms is the upper arm vertical, the forearm horizontal and the gripper pointing
forward (+x). Positive shoulder_lift leans the arm forward, positive elbow_flex/wrist_flex pitch the
forearm/gripper down, positive gripper opens. Lengths:
  * SO-101: link offsets of The Robot Studio's published SO-101 model (MuJoCo Menagerie
    `robotstudio_so101`): upper arm 112.6 mm, forearm 134.9 mm, wrist 61.1 mm; joint limits likewise.
  * SO-100: same servos and limits; link lengths of the SO-ARM100 model (Menagerie `trs_so_arm100`).
  * Koch v1.1: approximate CAD dimensions (upper arm ≈ 108 mm, forearm ≈ 100 mm); LeRobot's
    `koch_follower` reports body joints in -100..100 over each calibrated range by default
    (`use_degrees=False`), which is what this model does; the gripper is 0–100 like the SO arms.
  * Franka Panda: the manufacturer's modified Denavit–Hartenberg table, joint limits and link masses,
    with a parallel gripper (2 × 40 mm travel); degrees, gripper 0–100.
Collision geometry is capsules and boxes; a higher-fidelity MJCF can replace it (`--env.robot_model`, see
`robots.load_robot_model`).
"""

from __future__ import annotations

import numpy as np

from lerobot_juicer.envs.robots import (
    ArmJoint,
    GripperKind,
    GripperSpec,
    JointUnits,
    RobotSpec,
    anchors_from_modified_dh,
)

SO_LIMITS_DEG = [(-110, 110), (-100, 100), (-96.8, 96.8), (-95, 95), (-157.2, 162.8)]
SO_MOTORS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")
SO_AXES = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 1, 0), (1, 0, 0)]
# Gripper over the workspace centre, 12 cm up, pitched 85° down (the wrist limit), jaw 30 % open.
SO_HOME_DEG = (0.0, -5.0, -5.0, 85.0, 0.0, 30.0)


def _so_arm(
    name: str, anchors: list[tuple[float, float, float]], palm: float, finger: float, **kw
) -> RobotSpec:
    joints = tuple(
        ArmJoint(m, a, ax, lim, mass=ms)
        for m, a, ax, lim, ms in zip(
            SO_MOTORS, anchors, SO_AXES, SO_LIMITS_DEG, (0.12, 0.16, 0.15, 0.07, 0.09), strict=True
        )
    )
    return RobotSpec(
        name=name,
        lerobot_robot_type=f"{name}_follower",
        joints=joints,
        gripper=GripperSpec(
            kind=GripperKind.JAW,
            approach=(1, 0, 0),
            closing=(0, 1, 0),
            palm_offset=palm,
            finger_length=finger,
            q_range=(-4.0, 100.0),
            force_limit=2.0,
        ),
        units=JointUnits.DEGREES,
        home=SO_HOME_DEG,
        workspace_center=(0.20, 0.0),
        workspace_radius=0.07,
        kp=40.0,
        force_limit=3.0,  # the STS3215 stalls near 3 N·m at 7.4 V
        **kw,
    )


SO100 = _so_arm(
    "so100",
    [(0, 0, 0.0165), (0.0306, 0, 0.119), (0.0586, 0, 0.2316), (0.1935, 0, 0.2316), (0.2536, 0, 0.2316)],
    palm=0.035,
    finger=0.065,
    notes="SO-ARM100 link lengths; SO-101 joint limits (same STS3215 servos).",
)

SO101 = _so_arm(
    "so101",
    [(0, 0, 0.0624), (0.0304, 0, 0.1166), (0.0584, 0, 0.2292), (0.1933, 0, 0.2292), (0.2544, 0, 0.2292)],
    palm=0.04,
    finger=0.07,
    color=(1.0, 0.82, 0.12, 1.0),
    notes="Link offsets and limits of The Robot Studio's SO-101.",
)

KOCH = RobotSpec(
    name="koch",
    lerobot_robot_type="koch_follower",
    joints=tuple(
        ArmJoint(m, a, ax, lim, link_radius=0.014, mass=ms)
        for m, a, ax, lim, ms in zip(
            SO_MOTORS,
            [(0, 0, 0.03), (0, 0, 0.08), (0.025, 0, 0.188), (0.125, 0, 0.188), (0.16, 0, 0.188)],
            SO_AXES,
            [(-110, 110), (-100, 100), (-100, 100), (-100, 100), (-160, 160)],
            (0.09, 0.12, 0.08, 0.04, 0.05),
            strict=True,
        )
    ),
    gripper=GripperSpec(
        kind=GripperKind.JAW,
        approach=(1, 0, 0),
        closing=(0, 1, 0),
        palm_offset=0.025,
        finger_length=0.055,
        q_range=(-4.0, 90.0),
        force_limit=1.0,
    ),
    units=JointUnits.RANGE_M100_100,
    home=(0.0, 10.0, -30.0, 90.0, 0.0, 30.0),  # ±100 units: fractions of each joint's half range
    workspace_center=(0.16, 0.0),
    workspace_radius=0.05,
    kp=20.0,
    force_limit=1.4,  # XL430-W250 stall torque at 12 V
    color=(0.2, 0.45, 0.9, 1.0),
    notes="Approximate Koch v1.1 dimensions; koch_follower's default -100..100 body-joint units.",
)

_PANDA_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
]
_panda_frames = anchors_from_modified_dh(_PANDA_DH, flange_d=0.107)
PANDA = RobotSpec(
    name="panda",
    lerobot_robot_type="",
    joints=tuple(
        ArmJoint(f"joint_{i + 1}", anchor, axis, lim, link_radius=0.05, mass=mass)
        for i, ((anchor, axis), lim, mass) in enumerate(
            zip(
                _panda_frames[:-1],
                [(-166, 166), (-101, 101), (-166, 166), (-176, -4), (-166, 166), (-1, 215), (-166, 166)],
                (4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74),
                strict=True,
            )
        )
    ),
    gripper=GripperSpec(
        kind=GripperKind.PARALLEL,
        approach=_panda_frames[-1][1],
        closing=(0, 1, 0),
        palm_offset=0.107 + 0.0584,  # flange, then the hand up to the finger roots
        finger_length=0.054,
        finger_width=0.02,
        finger_thickness=0.012,
        closed_gap=0.0,
        q_range=(0.0, 0.04),
        force_limit=70.0,
        mass=0.7,
    ),
    units=JointUnits.DEGREES,
    home=(0.0, -5.0, 0.0, -131.0, 0.0, 126.0, 0.0, 50.0),  # tcp 30 cm above the workspace centre, down
    workspace_center=(0.5, 0.0),
    workspace_radius=0.15,
    kp=400.0,
    force_limit=87.0,
    armature=0.1,
    joint_damping=40.0,
    base_height=0.06,
    base_radius=0.09,
    color=(0.92, 0.92, 0.92, 1.0),
    wrist_camera=((0.0, 0.1, -0.1), 75.0),
    notes="Franka Emika Panda from its modified DH parameters.",
)

ROBOTS: dict[str, RobotSpec] = {r.name: r for r in (SO100, SO101, KOCH, PANDA)}


def get_robot(name: str) -> RobotSpec:
    """Look a robot up by name; unknown names get the list of valid ones."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; choose one of: {', '.join(ROBOTS)}") from None
