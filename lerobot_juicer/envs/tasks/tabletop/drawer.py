"""`drawer_<object>_<drawer>`: put one of four objects into the top, middle or bottom drawer and shut it
(ScalingUp's drawer domain, 12 tasks).

The cabinet is ScalingUp's generated one (shell, three drawers on 0..0.24 m slides with damping 50 and
friction loss 1, a handle rod in front of each), fixed; slide damping and friction scale with the layout
(`scaled_dynamics`), and every drawer uses the generator's 8 mm walls (its middle drawer's collision
walls are 10 mm). Moved: ScalingUp's cabinet stands at (0, 0.7) at yaw -π/5; ours at (0, 0.95) at
yaw -π/2, facing the arm's base. A 5-DoF wrist approaches only within the vertical plane through its
base, so a front grasp of a handle and a straight pull need the drawer axis in that plane (the
rotation); at 0.7 the fully opened top handle, 0.29 m from the base at ScalingUp's scale, is closer
than the SO arms can take it from the front, and at 0.95 every handle from shut (0.78 m) to fully
open (0.54 m) is within every arm's front grasp.

The objects are primitive stand-ins at the extents of ScalingUp's GSO meshes, with explicit masses;
each episode deals them to ScalingUp's four start areas in a random order, upright and resting on the
table (ScalingUp puts their origins at the table top). Every randomness level draws ScalingUp's ranges.
Success: the object inside the drawer's own box (its floor and walls, not the handle; `check_inside`
counts more than 25 % of the object's box, which an object lying in a shut drawer fills and one on the
cabinet misses) and that drawer closed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lerobot_juicer.envs.state_api import check_closed, check_inside
from lerobot_juicer.envs.tasks.base import PartInfo, Randomness, register_task, yaw_quat
from lerobot_juicer.envs.tasks.tabletop.base import SOURCE_TABLE_TOP, TabletopTask, source_point
from lerobot_juicer.envs.tasks.tabletop.objects import (
    add_link,
    add_object,
    add_primitive,
    add_slide,
    axis_quat,
    scaled_dynamics,
)

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec
    from lerobot_juicer.envs.state_api import EnvState

CABINET_AT = (0.0, 0.95, 0.05)
CABINET_YAW = -np.pi / 2  # drawers open along the cabinet's +x, toward the arm's base
# Shell boxes in the cabinet frame: (half-size, position).
SHELL = [
    ((0.144, 0.008, 0.212), (0.0, 0.156, 0.212)),
    ((0.144, 0.008, 0.212), (0.0, -0.156, 0.212)),
    ((0.144, 0.164, 0.008), (0.0, 0.0, 0.008)),
    ((0.144, 0.164, 0.008), (0.0, 0.0, 0.424)),
    ((0.008, 0.164, 0.212), (-0.136, 0.0, 0.212)),
]
DRAWERS = {"bottom": 0.084, "middle": 0.212, "top": 0.34}  # drawer body heights, at x = DRAWER_X
DRAWER_X = 0.024
# Drawer boxes in the drawer frame (MuJoCo's default density gives their mass, as in ScalingUp).
DRAWER_BOXES = [
    ((0.12, 0.14, 0.008), (0.0, 0.0, -0.052)),
    ((0.12, 0.008, 0.06), (0.0, 0.132, 0.0)),
    ((0.12, 0.008, 0.06), (0.0, -0.132, 0.0)),
    ((0.008, 0.14, 0.06), (0.112, 0.0, 0.0)),
    ((0.008, 0.14, 0.06), (-0.112, 0.0, 0.0)),
]
HANDLE_AT = (0.15, 0.0, 0.0)  # in the drawer frame; the rod runs along the drawer's y
HANDLE_ROD = (0.01, 0.03)  # radius, half-length
SLIDE_RANGE = (0.0, 0.24)
SLIDE = {"damping": 50.0, "frictionloss": 1.0}
CABINET_RGBA = (0.78, 0.7, 0.58, 1.0)
DRAWER_RGBA = (0.86, 0.8, 0.7, 1.0)

# ScalingUp's four start areas: x in LOCATION_X, y around each centre ± LOCATION_SPREAD.
LOCATION_X = (0.466, 0.566)
LOCATION_Y = (-0.464, -0.271, -0.077, 0.116)
LOCATION_SPREAD = 0.05

ALONG_Y = axis_quat((1, 0, 0), np.pi / 2)  # a cylinder turned from z onto the y axis


@dataclass(frozen=True)
class Shape:
    """A primitive stand-in for a GSO object: geoms (kind, half-size, position, quat) around its extent's
    centre, the mass (kg, scale 1) shared by volume, the width a jaw closes across, half its height."""

    geoms: tuple[tuple[str, tuple, tuple, tuple], ...]
    mass: float
    rgba: tuple[float, float, float, float]
    grasp_width: float
    half_height: float


def _capsule(a, b, radius: float) -> tuple[str, tuple, tuple, tuple]:
    """A capsule from point `a` to point `b` (its axis is the capsule's z)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = (b - a) / np.linalg.norm(b - a)
    pitch = np.arctan2(axis[0], axis[2])  # the capsules here lie in the x-z plane
    return "capsule", (radius, np.linalg.norm(b - a) / 2), tuple((a + b) / 2), axis_quat((0, 1, 0), pitch)


def _horse() -> tuple:
    """Torso, four legs and a neck-and-head capsule spanning the 0.185 × 0.046 × 0.123 m extent."""
    legs = [_capsule((x, y, -0.0535), (x, y, -0.01), 0.008) for x in (-0.06, 0.035) for y in (-0.012, 0.012)]
    torso = _capsule((-0.0695, 0.0, 0.005), (0.045, 0.0, 0.005), 0.023)
    head = _capsule((0.05, 0.0, 0.02), (0.081, 0.0, 0.05), 0.0115)
    return (torso, *legs, head)


def _upright(kind: str, size, z: float = 0.0) -> tuple[str, tuple, tuple, tuple]:
    return kind, tuple(size), (0.0, 0.0, z), (1.0, 0.0, 0.0, 0.0)


OBJECTS: dict[str, Shape] = {
    "vitamin_bottle": Shape(
        (
            _upright("cylinder", (0.031, 0.048), -0.0085),
            _upright("cylinder", (0.021, 0.0085), 0.048),
        ),  # + cap
        mass=0.15,
        rgba=(0.95, 0.95, 0.92, 1),
        grasp_width=0.062,
        half_height=0.0565,
    ),
    "purple_pencilcase": Shape(
        (_upright("box", (0.083, 0.035, 0.0355)),),
        mass=0.1,
        rgba=(0.48, 0.22, 0.62, 1),
        grasp_width=0.070,
        half_height=0.0355,
    ),
    "crayon_box": Shape(
        (_upright("box", (0.026, 0.0105, 0.041)),),
        mass=0.06,
        rgba=(0.98, 0.82, 0.1, 1),
        grasp_width=0.021,
        half_height=0.041,
    ),
    "horse_toy": Shape(
        _horse(), mass=0.12, rgba=(0.45, 0.28, 0.15, 1), grasp_width=0.046, half_height=0.0615
    ),
}


def _volume(kind: str, size) -> float:
    volumes = {
        "box": lambda s: 8 * s[0] * s[1] * s[2],
        "cylinder": lambda s: np.pi * s[0] ** 2 * 2 * s[1],
        "capsule": lambda s: np.pi * s[0] ** 2 * (2 * s[1] + 4 * s[0] / 3),
    }
    return float(volumes[kind](size))


def add_shape(spec: mujoco.MjSpec, name: str, shape: Shape, scale: float) -> None:
    body = add_object(spec, name, free=True)
    volumes = [_volume(kind, size) for kind, size, _, _ in shape.geoms]
    for (kind, size, pos, quat), volume in zip(shape.geoms, volumes, strict=True):
        mass = shape.mass * volume / sum(volumes)
        add_primitive(body, kind, size, scale, pos=pos, quat=quat, mass=mass, rgba=shape.rgba)


def add_cabinet(spec: mujoco.MjSpec, scale: float) -> None:
    """The fixed shell and its three drawers (`<x>_drawer`, slide `<x>_drawer_slide`, `<x>_drawer_handle`)."""
    cabinet = add_object(spec, "drawer", free=False)
    for size, pos in SHELL:
        add_primitive(cabinet, "box", size, scale, pos=pos, rgba=CABINET_RGBA)
    for level, z in DRAWERS.items():
        drawer = add_link(cabinet, "drawer", f"{level}_drawer", pos=scale * np.array([DRAWER_X, 0.0, z]))
        add_slide(
            drawer,
            f"drawer/{level}_drawer_slide",
            (1, 0, 0),
            [scale * v for v in SLIDE_RANGE],
            **scaled_dynamics("slide", scale, **SLIDE),
        )
        for size, pos in DRAWER_BOXES:
            add_primitive(drawer, "box", size, scale, pos=pos, rgba=DRAWER_RGBA)
        handle = add_link(drawer, "drawer", f"{level}_drawer_handle", pos=scale * np.asarray(HANDLE_AT))
        add_primitive(handle, "cylinder", HANDLE_ROD, scale, quat=ALONG_Y, rgba=(0.3, 0.3, 0.32, 1))


class DrawerTask(TabletopTask):
    """One (object, drawer) pair; the scene is the same for all twelve."""

    domain = "drawer"
    episode_seconds = 120.0
    target: ClassVar[str]
    drawer: ClassVar[str]
    parts = [
        PartInfo("drawer", "drawer", movable=False, joints=[f"drawer/{d}_drawer_slide" for d in DRAWERS]),
        *(PartInfo(name, "object", movable=True) for name in OBJECTS),
    ]

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        add_cabinet(spec, scale)
        for name, shape in OBJECTS.items():
            add_shape(spec, name, shape, scale)

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        s = self.scale
        poses = {"drawer": (source_point(CABINET_AT, s), yaw_quat(CABINET_YAW))}
        for (name, shape), area in zip(OBJECTS.items(), rng.permutation(len(LOCATION_Y)), strict=True):
            y = LOCATION_Y[area] + rng.uniform(-LOCATION_SPREAD, LOCATION_SPREAD)
            at = (rng.uniform(*LOCATION_X), y, SOURCE_TABLE_TOP + shape.half_height)
            poses[name] = (source_point(at, s), np.array([1.0, 0.0, 0.0, 0.0]))
        return poses

    def conditions(self, state: EnvState) -> list[bool]:
        drawer = f"{self.drawer} drawer"
        return [check_inside(state, self.target.replace("_", " "), drawer), check_closed(state, drawer)]


def _camel(name: str) -> str:
    return "".join(word.title() for word in name.split("_"))


for _object in OBJECTS:
    for _drawer in DRAWERS:
        _cls = type(
            f"Drawer{_camel(_object)}{_camel(_drawer)}",
            (DrawerTask,),
            {
                "__module__": __name__,
                "target": _object,
                "drawer": _drawer,
                "instruction": f"move the {_object.replace('_', ' ')} into the {_drawer} drawer",
            },
        )
        globals()[_cls.__name__] = register_task(f"drawer_{_object}_{_drawer}", f"Tabletop{_cls.__name__}")(
            _cls
        )
