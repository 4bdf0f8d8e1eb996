"""Rotations and rigid transforms, written once for the env, the experts, augmentation and teleop.

Poses are 4×4 homogeneous matrices and rotations 3×3 matrices; quaternions appear only at MuJoCo's
boundary (w, x, y, z) and the 6-D rotation only in end-effector actions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def make_pose(position: np.ndarray, rotation: np.ndarray | None = None) -> np.ndarray:
    """A 4×4 pose from a position and a 3×3 rotation (identity when omitted)."""
    pose = np.eye(4)
    pose[:3, 3] = position
    if rotation is not None:
        pose[:3, :3] = rotation
    return pose


def pose_from_quat(position: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """A 4×4 pose from MuJoCo's (w, x, y, z) quaternion convention."""
    w, x, y, z = np.asarray(quat_wxyz, float)
    return make_pose(position, Rotation.from_quat([x, y, z, w]).as_matrix())


def quat_wxyz(pose: np.ndarray) -> np.ndarray:
    """The (w, x, y, z) quaternion of a pose's rotation, for writing into MuJoCo's qpos."""
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    return np.array([w, x, y, z])


def invert(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (transpose the rotation rather than a general matrix inverse)."""
    rot = pose[:3, :3].T
    return make_pose(-rot @ pose[:3, 3], rot)


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """3×3 rotation by `angle` (rad) about a unit `axis` (right-hand rule)."""
    axis = np.asarray(axis, float)
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()


def rotation_from_vector(rotvec: np.ndarray) -> np.ndarray:
    """3×3 rotation of a rotation vector (axis × angle, rad); the identity for a zero vector."""
    return Rotation.from_rotvec(np.asarray(rotvec, float)).as_matrix()


def slerp_rotation(r0: np.ndarray, r1: np.ndarray, t: float) -> np.ndarray:
    """The rotation a fraction `t` of the way from `r0` to `r1` along the shortest arc."""
    return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([r0, r1])))(float(t)).as_matrix()


def rotation_cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine of the angle of the rotation between two 3×3 rotations, clipped to [-1, 1]."""
    return float(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0))


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two 3×3 rotations."""
    return float(np.arccos(rotation_cosine(a, b)))


def pose_distance(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(translation distance m, rotation angle rad) between two poses."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), rotation_angle(a[:3, :3], b[:3, :3])


def interpolate_poses(start: np.ndarray, goal: np.ndarray, fractions: np.ndarray) -> list[np.ndarray]:
    """Poses along the straight line start→goal: linear in position, slerped in rotation."""
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start[:3, :3], goal[:3, :3]])))
    rots = slerp(np.clip(fractions, 0.0, 1.0)).as_matrix()
    return [
        make_pose(start[:3, 3] + f * (goal[:3, 3] - start[:3, 3]), r)
        for f, r in zip(fractions, rots, strict=True)
    ]


def perpendicular(v: np.ndarray) -> np.ndarray:
    """Some unit vector perpendicular to `v` (stable for every direction)."""
    v = np.asarray(v, float) / np.linalg.norm(v)
    helper = np.array([1.0, 0.0, 0.0]) if abs(v[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    out = np.cross(v, helper)
    return out / np.linalg.norm(out)


def rot6d_to_matrix(r6: np.ndarray) -> np.ndarray:
    """Rotation matrix from its first two columns (the continuous 6-D representation), orthonormalised."""
    a1, a2 = np.asarray(r6[:3], float), np.asarray(r6[3:6], float)
    b1 = a1 / max(np.linalg.norm(a1), 1e-9)
    a2 = a2 - b1 * (b1 @ a2)
    b2 = a2 / max(np.linalg.norm(a2), 1e-9)
    return np.column_stack([b1, b2, np.cross(b1, b2)])


def matrix_to_rot6d(mat: np.ndarray) -> np.ndarray:
    """The 6-D representation of a rotation: its first two columns."""
    return np.concatenate([mat[:, 0], mat[:, 1]])


def euler_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of intrinsic x-y-z Euler angles (MuJoCo's default `euler` convention)."""
    x, y, z, w = Rotation.from_euler("XYZ", [roll, pitch, yaw]).as_quat()
    return np.array([w, x, y, z])


def random_quat(rng: np.random.Generator) -> np.ndarray:
    """A rotation drawn uniformly on SO(3) (w, x, y, z; w >= 0)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q
