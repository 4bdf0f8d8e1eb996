"""Rigid transforms as 4×4 homogeneous matrices: one representation for every primitive.

Grasps, placements and Cartesian segments all compose poses (part in tcp, tcp in world, goal of the
part relative to its parent), so they share these few helpers instead of juggling quaternions.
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


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two 3×3 rotations."""
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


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
