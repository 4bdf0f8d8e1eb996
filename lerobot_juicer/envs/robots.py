"""Robot arms as data: one kinematic table per arm, one builder that turns any table into an MjSpec.

Every arm is described at its *zero pose* (all joints at 0): the anchor and axis of each joint in the
robot's base frame, plus the gripper. Body frames are kept parallel to the base frame at that pose, so
a table of anchors is all the kinematics there is, and arms given as Denavit–Hartenberg parameters
(the Panda) are converted into the same table. Units follow LeRobot's real followers, so simulated and
real datasets share one schema.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    import mujoco

Vec3 = tuple[float, float, float]

GRIPPER_JOINT = "gripper"
ROBOT_CONTYPE = 2


class JointUnits(StrEnum):
    """How LeRobot's follower reports a body joint (MotorNormMode of `lerobot.motors`)."""

    DEGREES = "degrees"  # so100/so101_follower with use_degrees=True (their default)
    RANGE_M100_100 = "range_m100_100"  # koch_follower's default: -100..100 over the calibrated range


class GripperKind(StrEnum):
    JAW = "jaw"  # one fixed jaw and one hinged jaw (SO-100/101, Koch)
    PARALLEL = "parallel"  # two coupled sliding fingers (Panda)


@dataclass(frozen=True)
class ArmJoint:
    """One revolute arm joint; its link runs from this anchor to the next joint's anchor."""

    name: str
    anchor: Vec3  # metres, base frame, zero pose
    axis: Vec3  # base frame, zero pose; positive rotation follows the right-hand rule
    range_deg: tuple[float, float]
    link_radius: float = 0.016  # collision capsule radius of the link that follows the joint
    mass: float = 0.1  # kg, link mass (inertia comes from the capsule geometry)


@dataclass(frozen=True)
class GripperSpec:
    """Gripper geometry relative to the last arm joint (wrist roll), at the zero pose."""

    kind: GripperKind
    approach: Vec3  # unit vector out of the palm, towards the fingertips
    closing: Vec3  # unit vector across the fingers (from the fixed jaw to the moving one)
    palm_offset: float  # metres from the wrist-roll anchor to the finger roots along `approach`
    finger_length: float
    finger_width: float = 0.018  # extent along approach × closing
    finger_thickness: float = 0.006
    closed_gap: float = 0.004  # distance between the finger pads at q = 0
    # Jaw: hinge angle range (deg, 0 = fingers parallel). Parallel: per-finger travel range (m).
    q_range: tuple[float, float] = (-10.0, 100.0)
    force_limit: float = 5.0  # N (slide) or N·m (hinge) the gripper actuator can exert
    mass: float = 0.05

    # The tool-centre point lies this share of the finger length out from the finger roots.
    TCP_SHARE: ClassVar[float] = 0.6

    @property
    def tcp_from_roots(self) -> float:
        """Metres from the finger roots to the tcp, along `approach`."""
        return self.TCP_SHARE * self.finger_length

    @property
    def tips_past_tcp(self) -> float:
        """Metres the fingertips reach past the tcp, along `approach`."""
        return (1.0 - self.TCP_SHARE) * self.finger_length


@dataclass(frozen=True)
class RobotSpec:
    """Everything the simulator, the units layer and the tasks need to know about one arm."""

    name: str
    lerobot_robot_type: str  # the real follower this arm stands in for ("" when LeRobot has none)
    joints: tuple[ArmJoint, ...]
    gripper: GripperSpec
    units: JointUnits
    home: tuple[float, ...]  # real units (what `observation.state` reads at reset)
    workspace_center: tuple[float, float]  # metres, base frame: where tasks place their parts
    workspace_radius: float  # metres: parts stay within this distance of the centre
    kp: float = 40.0  # position gain, N·m/rad; critically damped through `dampratio`
    force_limit: float = 6.0  # N·m per arm joint
    armature: float = 0.01
    # Viscous joint damping, N·m·s/rad: `dampratio` damps at the zero-pose inertia, heavy arms need more
    # once extended.
    joint_damping: float = 0.05
    base_height: float = 0.04
    base_radius: float = 0.045
    color: tuple[float, float, float, float] = (0.95, 0.45, 0.1, 1.0)
    # Wrist camera: offset from the tcp in the tcp frame (x closing, y up over the jaws, z approach), fovy.
    wrist_camera: tuple[Vec3, float] = ((0.0, 0.045, -0.08), 75.0)
    notes: str = ""
    motor_names: tuple[str, ...] = field(init=False)

    def __post_init__(self):
        names = tuple(j.name for j in self.joints) + (GRIPPER_JOINT,)
        object.__setattr__(self, "motor_names", names)
        if len(self.home) != len(names):
            raise ValueError(f"robot {self.name!r}: home has {len(self.home)} values for {len(names)} motors")

    # ---------------------------------------------------------------- units
    @property
    def feature_names(self) -> list[str]:
        """LeRobot's feature names for state and action: `<motor>.pos`, in motor order."""
        return [f"{m}.pos" for m in self.motor_names]

    @property
    def sim_ranges(self) -> np.ndarray:
        """(n_motors, 2) joint ranges in simulator units (rad for hinges, m for sliding fingers)."""
        arm = np.deg2rad([j.range_deg for j in self.joints])
        grip = np.asarray(self.gripper.q_range, dtype=float)
        if self.gripper.kind is GripperKind.JAW:
            grip = np.deg2rad(grip)
        return np.vstack([arm, grip[None]])

    @property
    def real_ranges(self) -> np.ndarray:
        """(n_motors, 2) ranges in real units: what the action space of `joint` control accepts."""
        return np.stack([self.to_real(self.sim_ranges[:, 0]), self.to_real(self.sim_ranges[:, 1])], axis=1)

    def to_real(self, q: np.ndarray) -> np.ndarray:
        """Simulator joint values (arm rad + gripper) → LeRobot units (degrees or ±100, gripper 0–100)."""
        q = np.asarray(q, dtype=np.float64)
        lo, hi = self.sim_ranges[:, 0], self.sim_ranges[:, 1]
        out = np.empty_like(q)
        if self.units is JointUnits.DEGREES:
            out[..., :-1] = np.rad2deg(q[..., :-1])
        else:
            mid, half = (lo[:-1] + hi[:-1]) / 2, (hi[:-1] - lo[:-1]) / 2
            out[..., :-1] = (q[..., :-1] - mid) / half * 100.0
        out[..., -1] = (q[..., -1] - lo[-1]) / (hi[-1] - lo[-1]) * 100.0
        return out

    def to_sim(self, real: np.ndarray) -> np.ndarray:
        """Inverse of `to_real`."""
        real = np.asarray(real, dtype=np.float64)
        lo, hi = self.sim_ranges[:, 0], self.sim_ranges[:, 1]
        out = np.empty_like(real)
        if self.units is JointUnits.DEGREES:
            out[..., :-1] = np.deg2rad(real[..., :-1])
        else:
            mid, half = (lo[:-1] + hi[:-1]) / 2, (hi[:-1] - lo[:-1]) / 2
            out[..., :-1] = mid + real[..., :-1] / 100.0 * half
        out[..., -1] = lo[-1] + real[..., -1] / 100.0 * (hi[-1] - lo[-1])
        return out

    # ---------------------------------------------------------------- geometry helpers
    @property
    def tcp_anchor(self) -> np.ndarray:
        """Tool-centre point at the zero pose: between the finger pads, `GripperSpec.TCP_SHARE` along them."""
        g = self.gripper
        return np.asarray(self.joints[-1].anchor) + np.asarray(g.approach) * (
            g.palm_offset + g.tcp_from_roots
        )

    @property
    def reach(self) -> float:
        """Upper bound of the arm's reach from the first joint (sum of link lengths to the tcp)."""
        pts = [np.asarray(j.anchor) for j in self.joints] + [self.tcp_anchor]
        return float(sum(np.linalg.norm(b - a) for a, b in zip(pts[1:-1], pts[2:], strict=False)))


def anchors_from_modified_dh(rows: list[tuple[float, float, float]], flange_d: float) -> list[tuple]:
    """Zero-pose joint anchors and axes from Craig's modified DH table rows (a, d, alpha).

    Returns one (anchor, axis) per joint, then the flange (anchor, approach axis) last.
    """
    t = np.eye(4)
    out = []
    for a, d, alpha in [*rows, (0.0, flange_d, 0.0)]:
        ca, sa = np.cos(alpha), np.sin(alpha)
        step = np.array([[1, 0, 0, a], [0, ca, -sa, -sa * d], [0, sa, ca, ca * d], [0, 0, 0, 1]])
        t = t @ step
        out.append((tuple(np.round(t[:3, 3], 6)), tuple(np.round(t[:3, 2], 6))))
    return out


# -------------------------------------------------------------------- MjSpec builder
def _quat_from_frame(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation whose columns are x, z × x, z."""
    import mujoco

    x = x / np.linalg.norm(x)
    z = z - x * (x @ z)
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
    return quat


def look_at_quat(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera orientation looking from `eye` at `target` (MuJoCo cameras look along their -z)."""
    back = np.asarray(eye, float) - np.asarray(target, float)
    back /= np.linalg.norm(back)
    right = np.cross(np.asarray(up, float), back)
    if np.linalg.norm(right) < 1e-9:  # looking straight along `up`: any perpendicular will do
        right = np.cross([1.0, 0.0, 0.0] if abs(back[0]) < 0.9 else [0.0, 1.0, 0.0], back)
    return _quat_from_frame(right, back)


def build_robot_spec(robot: RobotSpec) -> mujoco.MjSpec:
    """Compose the arm as a standalone MjSpec (base at the origin), ready to `attach` into a scene.

    Carries position actuators named after the motors, a `tcp` site (z = approach, x = closing) and
    a `wrist` camera. Links are gravity-compensated, as real servo arms hold their pose.
    """
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = robot.name
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # every angle in this package is in radians inside the simulator
    mat = spec.add_material(name="body")
    mat.rgba = list(robot.color)
    dark = spec.add_material(name="dark")
    dark.rgba = [0.15, 0.15, 0.17, 1.0]

    base = spec.worldbody.add_body(name="base")
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[robot.base_radius, robot.base_height / 2, 0],
        pos=[0, 0, robot.base_height / 2],
        material="dark",
        mass=0.5,
    )

    anchors = [np.asarray(j.anchor, float) for j in robot.joints]
    parent, parent_anchor = base, np.zeros(3)
    ranges = robot.sim_ranges
    for i, joint in enumerate(robot.joints):
        body = parent.add_body(name=joint.name, pos=list(anchors[i] - parent_anchor), gravcomp=1.0)
        body.add_joint(
            name=joint.name,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=list(joint.axis),
            range=list(ranges[i]),
            armature=robot.armature,
            damping=robot.joint_damping,
        )
        end = (anchors[i + 1] if i + 1 < len(anchors) else robot.tcp_anchor) - anchors[i]
        if i + 1 == len(anchors):  # the wrist-roll link ends at the palm (its cap too), not at the tcp
            end = np.asarray(robot.gripper.approach) * max(robot.gripper.palm_offset - joint.link_radius, 0.0)
        if np.linalg.norm(end) > 1e-6:
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, *end],
                size=[joint.link_radius, 0, 0],
                material="body",
                mass=joint.mass,
            )
        else:
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[joint.link_radius, 0, 0],
                material="body",
                mass=joint.mass,
            )
        act = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=robot.kp, dampratio=1.0)
        act.ctrlrange = list(ranges[i])
        act.forcerange = [-robot.force_limit, robot.force_limit]
        act.forcelimited = True
        parent, parent_anchor = body, anchors[i]

    _add_gripper(spec, parent, robot, ranges[-1])
    # The simplified capsules overlap at bent elbows, so the arm does not collide with itself: robot
    # geoms (contype 2, conaffinity 1) still touch the table and the parts (MuJoCo's default 1/1).
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = ROBOT_CONTYPE, 1
    return spec


def load_robot_model(path: str | Path, robot: RobotSpec) -> mujoco.MjSpec:
    """A user's (or MuJoCo Menagerie's) MJCF of the arm, checked against what the env relies on.

    The file must name its joints and position actuators after the motors (`shoulder_pan` … `gripper`),
    and carry a `tcp` site (z along the approach, x across the fingers) and a `wrist` camera; units and
    ranges stay the RobotSpec's, since they are the real follower's calibration.
    """
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"robot model {path} does not exist")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as e:
        raise ValueError(f"robot model {path} is not a valid MJCF file: {e}") from e
    joints = {j.name for j in spec.joints}
    actuators = {a.name for a in spec.actuators}
    missing = [f"joint {m!r}" for m in robot.motor_names if m not in joints]
    missing += [f"actuator {m!r}" for m in robot.motor_names if m not in actuators]
    missing += [] if spec.site("tcp") is not None else ["site 'tcp'"]
    missing += [] if spec.camera("wrist") is not None else ["camera 'wrist'"]
    if missing:
        raise ValueError(
            f"robot model {path} lacks {', '.join(missing)} (needed for robot {robot.name!r}; "
            "rename them in the file)"
        )
    spec.compiler.degree = False
    return spec


def robot_model_spec(robot: RobotSpec, path: str | Path | None = None) -> mujoco.MjSpec:
    """The arm's MjSpec: the built-in model, or the MJCF file at `path`."""
    return build_robot_spec(robot) if path is None else load_robot_model(path, robot)


def _add_gripper(spec: mujoco.MjSpec, wrist: mujoco.MjsBody, robot: RobotSpec, q_range: np.ndarray) -> None:
    import mujoco

    g = robot.gripper
    approach, closing = np.asarray(g.approach, float), np.asarray(g.closing, float)
    normal = np.cross(approach, closing)
    palm = approach * g.palm_offset
    half_pad = [g.finger_length / 2, g.finger_thickness / 2, g.finger_width / 2]
    finger_quat = _quat_from_frame(approach, normal)  # finger box: x along approach, y along closing
    pad_kwargs = {
        "type": mujoco.mjtGeom.mjGEOM_BOX,
        "size": half_pad,
        "quat": list(finger_quat),
        "friction": [1.5, 0.01, 0.001],
        "condim": 4,
        "solref": [0.005, 1.0],
        "priority": 1,
        "material": "dark",
    }
    wrist.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.008, g.closed_gap / 2 + g.finger_thickness + 0.012, g.finger_width / 2],
        pos=list(palm - approach * 0.008),
        quat=list(finger_quat),
        material="body",
        mass=g.mass,
    )
    offset = g.closed_gap / 2 + g.finger_thickness / 2
    finger_mid = palm + approach * (g.finger_length / 2)
    tcp = palm + approach * g.tcp_from_roots
    if g.kind is GripperKind.JAW:
        wrist.add_geom(
            name="fixed_jaw", pos=list(finger_mid - closing * offset), mass=g.mass / 2, **pad_kwargs
        )
        jaw = wrist.add_body(name="moving_jaw", pos=list(palm + closing * offset), gravcomp=1.0)
        jaw.add_joint(
            name=GRIPPER_JOINT,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=list(normal),
            range=list(q_range),
            armature=0.002,
            damping=0.02,
        )
        jaw.add_geom(
            name="moving_jaw", pos=list(approach * (g.finger_length / 2)), mass=g.mass / 2, **pad_kwargs
        )
        act = spec.add_actuator(name=GRIPPER_JOINT, target=GRIPPER_JOINT, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=g.force_limit / 0.3, dampratio=1.0)
    else:
        for side, sign in (("left", -1.0), ("right", 1.0)):
            finger = wrist.add_body(name=f"{side}_finger", pos=list(palm), gravcomp=1.0)
            joint_name = GRIPPER_JOINT if side == "right" else "gripper_mirror"
            finger.add_joint(
                name=joint_name,
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=list(closing * sign),
                range=list(q_range),
                armature=0.01,
                damping=1.0,
            )
            finger.add_geom(
                name=f"{side}_finger",
                pos=list(approach * (g.finger_length / 2) + closing * sign * offset),
                mass=g.mass / 2,
                **pad_kwargs,
            )
        eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="gripper_mirror", name2=GRIPPER_JOINT)
        eq.data[:5] = [0, 1, 0, 0, 0]
        act = spec.add_actuator(name=GRIPPER_JOINT, target=GRIPPER_JOINT, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=g.force_limit / 0.01, dampratio=1.0)
    act.ctrlrange = list(q_range)
    act.forcerange = [-g.force_limit, g.force_limit]
    act.forcelimited = True

    tcp_quat = _quat_from_frame(closing, approach)
    wrist.add_site(
        name="tcp", pos=list(tcp), quat=list(tcp_quat), size=[0.004, 0, 0], rgba=[1, 0, 0, 0.4], group=4
    )
    cam_offset, fovy = robot.wrist_camera
    rot = np.column_stack([closing, np.cross(approach, closing), approach])  # tcp frame axes in body frame
    eye = tcp + rot @ np.asarray(cam_offset, float)
    target = tcp + approach * 0.02
    wrist.add_camera(name="wrist", pos=list(eye), quat=list(look_at_quat(eye, target, rot[:, 1])), fovy=fovy)
