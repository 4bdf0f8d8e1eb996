"""Parametric part geometry from primitives: MuJoCo collides meshes by their convex hulls, so holes
and sockets are built from boxes, which keeps the clearance exact (1–2 mm) and collisions cheap."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.base import PART_PREFIX

if TYPE_CHECKING:
    import mujoco

PART_FRICTION = [1.0, 0.005, 0.0001]


def add_part_body(parent: mujoco.MjsBody, name: str, movable: bool) -> mujoco.MjsBody:
    """A part's body: movable parts get a free joint of the same name; fixed ones are mocap bodies,
    static for the physics but placeable at every reset (their pose is part of the saved state)."""
    body = parent.add_body(name=PART_PREFIX + name, mocap=not movable)
    if movable:
        body.add_freejoint(name=PART_PREFIX + name)
    return body


def _add_geom(body: mujoco.MjsBody, kind: str, size, pos, quat, rgba, mass, name) -> mujoco.MjsGeom:
    """A part's geom of MuJoCo type `kind` ("box", "cylinder", "sphere") with the parts' friction and
    torsional friction (condim 4)."""
    import mujoco

    geom = body.add_geom(
        type=getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}"),
        size=list(size),
        pos=list(pos),
        quat=list(quat),
        friction=PART_FRICTION,
        condim=4,
        **({"name": name} if name else {}),
    )
    if rgba is not None:
        geom.rgba = list(rgba)
    if mass is not None:
        geom.mass = mass
    return geom


def add_box(
    body: mujoco.MjsBody,
    half: tuple,
    pos=(0, 0, 0),
    quat=(1, 0, 0, 0),
    rgba=None,
    mass=None,
    name: str | None = None,
) -> mujoco.MjsGeom:
    return _add_geom(body, "box", half, pos, quat, rgba, mass, name)


def add_cylinder(
    body: mujoco.MjsBody,
    radius: float,
    half_length: float,
    pos=(0, 0, 0),
    rgba=None,
    mass: float | None = None,
    name: str | None = None,
) -> mujoco.MjsGeom:
    """A cylinder along the body's z axis."""
    return _add_geom(body, "cylinder", (radius, half_length, 0), pos, (1, 0, 0, 0), rgba, mass, name)


def add_sphere(
    body: mujoco.MjsBody, radius: float, pos=(0, 0, 0), rgba=None, mass: float | None = None
) -> mujoco.MjsGeom:
    return _add_geom(body, "sphere", (radius, 0, 0), pos, (1, 0, 0, 0), rgba, mass, None)


def add_square_socket(
    body: mujoco.MjsBody,
    center,
    inner_half: float,
    wall: float,
    height: float,
    rgba,
    mass: float | None = None,
) -> None:
    """Four walls around a square hole of side 2·inner_half, standing on `center` (its floor level)."""
    cx, cy, cz = center
    outer = inner_half + wall
    for sign in (-1, 1):
        add_box(
            body,
            (outer, wall / 2, height / 2),
            (cx, cy + sign * (inner_half + wall / 2), cz + height / 2),
            rgba=rgba,
            mass=mass,
        )
        add_box(
            body,
            (wall / 2, inner_half, height / 2),
            (cx + sign * (inner_half + wall / 2), cy, cz + height / 2),
            rgba=rgba,
            mass=mass,
        )


def add_ring_socket(
    body: mujoco.MjsBody,
    center,
    inner_radius: float,
    wall: float,
    height: float,
    rgba,
    segments: int = 12,
    mass: float | None = None,
    top_inner_radius: float | None = None,
) -> None:
    """A ring of `segments` boxes whose inner faces are tangent to a circle of `inner_radius`; with
    `top_inner_radius` the inner faces lean in (or out) to that radius at the top: a frustum shell.

    The boxes overlap at their corners so that a cylinder cannot slip between them.
    """
    cx, cy, cz = center
    top = inner_radius if top_inner_radius is None else top_inner_radius
    lean = np.arctan2(inner_radius - top, height)  # rad from vertical, inward going up when positive
    half_chord = (max(inner_radius, top) + wall) * np.tan(np.pi / segments) * 1.05
    r_mid = (inner_radius + top) / 2 + wall / (2 * np.cos(lean))
    tilt = (np.cos(-lean / 2), 0.0, np.sin(-lean / 2), 0.0)  # about the box's tangent (local y) axis
    for k in range(segments):
        a = 2 * np.pi * k / segments
        yaw = (np.cos(a / 2), 0.0, 0.0, np.sin(a / 2))
        add_box(
            body,
            (wall / 2, half_chord, np.hypot(height, inner_radius - top) / 2),
            (cx + r_mid * np.cos(a), cy + r_mid * np.sin(a), cz + height / 2),
            quat=quat_mul(yaw, tilt),
            rgba=rgba,
            mass=mass,
        )


def quat_mul(a, b) -> np.ndarray:
    """The product a·b of two (w, x, y, z) quaternions."""
    import mujoco

    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out
