"""Building blocks of the tabletop objects: bodies named for the state API, primitives with explicit masses.

Names follow the scene convention (`part/<object>`, links `part/<object>/<link>`), so `"top drawer
handle"` resolves in the state API. Sizes are given in ScalingUp's metres and multiplied by the layout
scale here, masses by its cube: a domain's code reads like the reference's tables.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.base import PART_PREFIX

if TYPE_CHECKING:
    import mujoco

# Graspable surfaces (handles, blocks, toys): ScalingUp's `graspable_collision` friction, soft enough
# torsion that a jaw can turn a handle.
GRASPABLE_FRICTION = (0.99, 0.005, 0.0001)
# Shells and walls that objects slide along (ScalingUp's target boxes and mailbox use low friction).
SLIPPERY_FRICTION = (0.1, 0.005, 0.0001)


def add_object(
    spec: mujoco.MjSpec, name: str, *, free: bool, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)
) -> mujoco.MjsBody:
    """An object's root body: free objects get a free joint named like the body; fixed ones are mocap
    bodies (static for the physics, placed at every reset, their pose part of the saved state)."""
    body = spec.worldbody.add_body(name=PART_PREFIX + name, pos=list(pos), quat=list(quat), mocap=not free)
    if free:
        body.add_freejoint(name=PART_PREFIX + name)
    return body


def add_link(
    parent: mujoco.MjsBody, obj: str, link: str, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)
) -> mujoco.MjsBody:
    """A child link `part/<obj>/<link>` of `parent` (give it a joint with `add_hinge` / `add_slide`)."""
    return parent.add_body(name=f"{PART_PREFIX}{obj}/{link}", pos=list(pos), quat=list(quat))


def add_hinge(body: mujoco.MjsBody, name: str, axis, limits, **dynamics) -> mujoco.MjsJoint:
    """A revolute joint `part/<name>` with range `limits` (rad); `dynamics`: damping, stiffness,
    springref, armature, frictionloss as MuJoCo spells them."""
    import mujoco

    return _add_joint(body, name, mujoco.mjtJoint.mjJNT_HINGE, axis, limits, dynamics)


def add_slide(body: mujoco.MjsBody, name: str, axis, limits, **dynamics) -> mujoco.MjsJoint:
    """A prismatic joint `part/<name>` with range `limits` (m, already scaled)."""
    import mujoco

    return _add_joint(body, name, mujoco.mjtJoint.mjJNT_SLIDE, axis, limits, dynamics)


def _add_joint(body, name, kind, axis, limits, dynamics) -> mujoco.MjsJoint:
    joint = body.add_joint(name=PART_PREFIX + name, type=kind, axis=list(axis), range=list(limits))
    joint.limited = 1
    for key, value in dynamics.items():
        current = getattr(joint, key)
        if np.ndim(current) and not np.ndim(value):  # stiffness, damping: polynomial coefficients
            value = [value] + [0.0] * (len(current) - 1)
        setattr(joint, key, value)
    return joint


def axis_quat(axis, angle: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a turn by `angle` (rad) about `axis`."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (float(np.cos(angle / 2)), *(float(v) for v in np.sin(angle / 2) * axis))


def add_primitive(
    body: mujoco.MjsBody,
    kind: str,
    size,
    scale: float,
    *,
    pos=(0.0, 0.0, 0.0),
    quat=(1.0, 0.0, 0.0, 0.0),
    mass: float | None = None,
    rgba=(0.7, 0.7, 0.7, 1.0),
    friction=GRASPABLE_FRICTION,
    collides: bool = True,
    name: str | None = None,
) -> mujoco.MjsGeom:
    """A box / cylinder / capsule / sphere / ellipsoid with ScalingUp-frame `size` (MuJoCo half-sizes)
    and `pos`, scaled by `scale`; `mass` (kg at scale 1) scales with its cube. Visual-only geoms
    (`collides=False`) carry no mass."""
    import mujoco

    kinds = {
        "box": mujoco.mjtGeom.mjGEOM_BOX,
        "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
        "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    }
    if kind not in kinds:
        raise ValueError(f"unknown primitive {kind!r}; choose one of: {', '.join(kinds)}")
    kwargs = {"name": name} if name else {}
    geom = body.add_geom(
        type=kinds[kind],
        size=[scale * v for v in size],
        pos=[scale * v for v in pos],
        quat=list(quat),
        rgba=list(rgba),
        friction=list(friction),
        condim=4,
        **kwargs,
    )
    if not collides:
        geom.contype = 0
        geom.conaffinity = 0
        geom.group = 1
        geom.mass = 0.0
    elif mass is not None:
        geom.mass = mass * scale**3
    return geom


# Powers of the layout scale each joint parameter carries when lengths scale by s, masses by s³ and time
# stays (gravity unchanged): hinge torques go as weight × lever (s⁴), rotor inertia as mass × length² (s⁵);
# slide forces as weight (s³), per unit of speed or travel (both ∝ s) as s².
_DYNAMICS_POWER = {
    "hinge": {"damping": 4, "stiffness": 4, "frictionloss": 4, "armature": 5, "springref": 0},
    "slide": {"damping": 2, "stiffness": 2, "frictionloss": 3, "armature": 3, "springref": 1},
}


def scaled_dynamics(kind: str, scale: float, **values: float) -> dict[str, float]:
    """ScalingUp's joint parameters (`damping=5, armature=0.008`, ...) for a layout scaled by `scale`, so
    that a scaled lid or drawer asks the same share of its weight to move as the original: pass the
    result to `add_hinge` / `add_slide`."""
    if kind not in _DYNAMICS_POWER:
        raise ValueError(f"unknown joint kind {kind!r}; choose one of: {', '.join(_DYNAMICS_POWER)}")
    powers = _DYNAMICS_POWER[kind]
    unknown = sorted(set(values) - set(powers))
    if unknown:
        raise ValueError(f"unknown joint parameter {unknown[0]!r}; choose from: {', '.join(powers)}")
    return {key: value * scale ** powers[key] for key, value in values.items()}
