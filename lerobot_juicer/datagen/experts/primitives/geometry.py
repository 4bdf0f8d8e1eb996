"""Part and link geometry as trimesh meshes, rebuilt from the MuJoCo geoms of a body.

Grasp sampling needs surfaces with normals and ray casts (antipodal checks, object thickness), and
placement needs a link's upward-facing surfaces; the tasks build their objects from primitives, so
the mesh is exact and stays in sync with whatever geometry a task declares (and with model fields a
task edits per episode) — no separate mesh files.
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


def _capsule(size: np.ndarray) -> trimesh.Trimesh:
    # MuJoCo's size is (radius, half-length of the cylindrical part); trimesh's height is that part's length.
    return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[16, 16])


def _ellipsoid(size: np.ndarray) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.apply_scale(size[:3])
    return mesh


def _sphere(size: np.ndarray) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=2, radius=size[0])


# MuJoCo geom type → mesh builder in the geom frame; objects use only these primitives.
GEOM_MESHES: dict[int, Callable[[np.ndarray], trimesh.Trimesh]] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): _box,
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): _cylinder,
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): _capsule,
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): _ellipsoid,
    int(mujoco.mjtGeom.mjGEOM_SPHERE): _sphere,
}


def geom_mesh(model: mujoco.MjModel, geom: int) -> trimesh.Trimesh:
    """One geom as a mesh in its body's frame.

    Raises:
        ValueError: its type has no mesh builder (add one to `GEOM_MESHES`).
    """
    build = GEOM_MESHES.get(int(model.geom_type[geom]))
    if build is None:
        body = model.body(model.geom_bodyid[geom]).name
        raise ValueError(f"body {body!r}: geom {geom} has type {model.geom_type[geom]} with no mesh builder")
    mesh = build(model.geom_size[geom])
    mesh.apply_transform(pose_from_quat(model.geom_pos[geom], model.geom_quat[geom]))
    return mesh


def body_mesh(model: mujoco.MjModel, body: int, colliding_only: bool = False) -> trimesh.Trimesh:
    """The body's own geoms (not its children's) as one mesh in the body frame; `colliding_only` leaves
    out visual geoms (those with contype and conaffinity 0).

    Raises:
        ValueError: a geom type has no mesh builder (add one to `GEOM_MESHES`), or there is no geom.
    """
    name = model.body(body).name
    meshes = [
        geom_mesh(model, g)
        for g in np.flatnonzero(model.geom_bodyid == body)
        if not (colliding_only and model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0)
    ]
    if not meshes:
        raise ValueError(f"body {name!r} has no {'colliding ' if colliding_only else ''}geoms")
    return trimesh.util.concatenate(meshes)


def part_mesh(model: mujoco.MjModel, part: str) -> trimesh.Trimesh:
    """The part's geoms as one mesh in the part's body frame (see `body_mesh`)."""
    return body_mesh(model, model.body(PART_PREFIX + part).id)


def handle_mesh(model: mujoco.MjModel, part: str, geom: str) -> trimesh.Trimesh:
    """The part's geom named `geom` (a knob, a finial) as a mesh in the part's body frame.

    Raises:
        ValueError: the part has no geom of that name (the error lists its named geoms).
    """
    body = model.body(PART_PREFIX + part).id
    ids = np.flatnonzero(model.geom_bodyid == body)
    named = {model.geom(int(g)).name: int(g) for g in ids if model.geom(int(g)).name}
    if geom not in named:
        raise ValueError(
            f"part {part!r} has no geom {geom!r} to hold it by; its named geoms: {', '.join(named)}"
        )
    return geom_mesh(model, named[geom])


def section_radius(mesh: trimesh.Trimesh, axis: np.ndarray, at: float) -> float | None:
    """The largest distance from the line through the origin along unit `axis` of the part's surface where
    the plane `axis · x = at` cuts it (a round part's radius at that height: a base's knob, not its disc);
    None where the plane misses the part."""
    axis = np.asarray(axis, float)
    points = trimesh.intersections.mesh_plane(mesh, axis, axis * at).reshape(-1, 3)
    if not len(points):
        return None
    return float(np.max(np.linalg.norm(points - np.outer(points @ axis, axis), axis=1)))


@dataclass(frozen=True)
class SurfaceSamples:
    """Points on a part's surface with their outward normals (body frame)."""

    points: np.ndarray  # (n, 3)
    normals: np.ndarray  # (n, 3), unit


def sample_surface(mesh: trimesh.Trimesh, count: int, rng: np.random.Generator) -> SurfaceSamples:
    """Area-uniform surface samples, reproducible through `rng` (trimesh draws from it directly)."""
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=rng)
    return SurfaceSamples(np.asarray(points), np.asarray(mesh.face_normals[faces]))


def upward_samples(
    mesh: trimesh.Trimesh,
    world_from_body: np.ndarray,
    count: int,
    rng: np.random.Generator,
    min_normal_z: float,
) -> SurfaceSamples:
    """World-frame surface samples of a body whose outward normal points up (normal_z >= `min_normal_z`):
    where something can be set down on it. `count` samples are drawn over the whole surface and the
    upward ones kept, so their number is random and may be 0."""
    samples = sample_surface(mesh, count, rng)
    rot = world_from_body[:3, :3]
    points = samples.points @ rot.T + world_from_body[:3, 3]
    normals = samples.normals @ rot.T
    up = normals[:, 2] >= min_normal_z
    return SurfaceSamples(points[up], normals[up])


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
        self._pieces: list[tuple[np.ndarray, np.ndarray]] | None = None  # (normals, offsets) per primitive

    def inside(self, points: np.ndarray, margin: float = 1e-6) -> np.ndarray:
        """Whether each point lies strictly inside one of the mesh's pieces (its primitives, each convex)."""
        if self._pieces is None:
            self._pieces = []
            for piece in self.mesh.split(only_watertight=False):
                normals = np.asarray(piece.face_normals)
                self._pieces.append((normals, np.einsum("fk,fk->f", normals, piece.triangles[:, 0])))
        points = np.atleast_2d(points)
        out = np.zeros(len(points), bool)
        for normals, offsets in self._pieces:
            out |= np.all(points @ normals.T - offsets < -margin, axis=1)
        return out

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
