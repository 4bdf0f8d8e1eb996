"""Part geometry as trimesh meshes, rebuilt from the MuJoCo geoms of a part's body.

Grasp sampling needs surfaces with normals and ray casts (antipodal checks, object thickness); the
tasks build their parts from boxes and cylinders, so the mesh is exact and stays in sync with
whatever geometry a task declares — no separate mesh files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

from lerobot_juicer.envs.tasks.base import PART_PREFIX
from lerobot_juicer.transforms import pose_from_quat

CYLINDER_SECTIONS = 48


def _box(size: np.ndarray) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=2.0 * size[:3])


def _cylinder(size: np.ndarray) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=CYLINDER_SECTIONS)


# MuJoCo geom type → mesh builder in the geom frame; parts use only these primitives.
GEOM_MESHES: dict[int, Callable[[np.ndarray], trimesh.Trimesh]] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): _box,
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): _cylinder,
}


def part_mesh(model: mujoco.MjModel, part: str) -> trimesh.Trimesh:
    """The part's geoms as one mesh in the part's body frame.

    Raises:
        ValueError: the part has a geom type without a mesh builder (add one to `GEOM_MESHES`).
    """
    body = model.body(PART_PREFIX + part).id
    meshes = []
    for g in np.flatnonzero(model.geom_bodyid == body):
        build = GEOM_MESHES.get(int(model.geom_type[g]))
        if build is None:
            raise ValueError(f"part {part!r}: geom {g} has type {model.geom_type[g]} with no mesh builder")
        mesh = build(model.geom_size[g])
        mesh.apply_transform(pose_from_quat(model.geom_pos[g], model.geom_quat[g]))
        meshes.append(mesh)
    if not meshes:
        raise ValueError(f"part {part!r} has no geoms")
    return trimesh.util.concatenate(meshes)


@dataclass(frozen=True)
class SurfaceSamples:
    """Points on a part's surface with their outward normals (body frame)."""

    points: np.ndarray  # (n, 3)
    normals: np.ndarray  # (n, 3), unit


def sample_surface(mesh: trimesh.Trimesh, count: int, rng: np.random.Generator) -> SurfaceSamples:
    """Area-uniform surface samples, reproducible through `rng` (trimesh draws from it directly)."""
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=rng)
    return SurfaceSamples(np.asarray(points), np.asarray(mesh.face_normals[faces]))


class RayCaster:
    """Nearest hits of rays on a mesh (Möller–Trumbore over all triangles, vectorised).

    Part meshes have a few hundred triangles, so brute force beats building an acceleration
    structure, and it needs no optional dependency (trimesh's ray module wants `rtree`).
    """

    def __init__(self, mesh: trimesh.Trimesh):
        self.mesh = mesh
        tri = np.asarray(mesh.triangles)
        self._v0 = tri[:, 0]
        self._e1 = tri[:, 1] - tri[:, 0]
        self._e2 = tri[:, 2] - tri[:, 0]
        self._normals = np.asarray(mesh.face_normals)

    def first_hits(
        self, origins: np.ndarray, directions: np.ndarray, chunk: int = 256
    ) -> tuple[np.ndarray, np.ndarray]:
        """(distance, outward normal) of the nearest hit ahead of each ray; inf / 0 where it misses."""
        origins, directions = np.atleast_2d(origins), np.atleast_2d(directions)
        dist = np.full(len(origins), np.inf)
        normals = np.zeros((len(origins), 3))
        for lo in range(0, len(origins), chunk):
            o, d = origins[lo : lo + chunk, None, :], directions[lo : lo + chunk, None, :]
            p = np.cross(d, self._e2)
            det = np.einsum("rtk,tk->rt", p, self._e1)
            ok = np.abs(det) > 1e-12
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            s = o - self._v0
            u = np.einsum("rtk,rtk->rt", s, p) * inv
            q = np.cross(s, self._e1)
            v = np.einsum("rtk,rtk->rt", np.broadcast_to(d, q.shape), q) * inv
            t = np.einsum("rtk,tk->rt", q, self._e2) * inv
            hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
            t = np.where(hit, t, np.inf)
            best = np.argmin(t, axis=1)
            rows = np.arange(len(best))
            dist[lo : lo + chunk] = t[rows, best]
            normals[lo : lo + chunk] = np.where(np.isfinite(t[rows, best])[:, None], self._normals[best], 0.0)
        return dist, normals
