"""The task layer: which parts exist, where they start, and when they count as assembled.

A task is a class registered under a name; adding `round_table` or `square_table` later means one
more class that lists its parts and assemblies — the env, the success check, the state API and the
scene description work from those lists unchanged.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec

PART_PREFIX = "part/"
_LANGUAGE = json.loads((Path(__file__).parent / "task_language.json").read_text())


class Randomness(StrEnum):
    """Initial-state randomness, as FurnitureSim's low/med/high."""

    LOW = "low"
    MED = "med"
    HIGH = "high"


# Fractions of the robot's workspace radius (position) and degrees of yaw the parts are scattered by.
RANDOMNESS_SCALE: dict[Randomness, tuple[float, float]] = {
    Randomness.LOW: (0.08, 10.0),
    Randomness.MED: (0.25, 45.0),
    Randomness.HIGH: (0.5, 180.0),
}


class Symmetry(StrEnum):
    NONE = "none"
    AXIAL = "axial"  # any rotation about the part's z axis looks the same (a round leg)
    SQUARE = "square"  # quarter turns about z look the same (a square peg)
    CYLINDER = "cylinder"  # a plain round rod: any turn about z, and either end first


@dataclass(frozen=True)
class Assembly:
    """`child` is assembled when its pose relative to `parent` is within tolerance of `rel_pos/rel_quat`,
    the robot no longer touches it (released, not pushed) and it is at rest.

    Pose thresholds default to FurnitureSim's: 5 mm per axis and a rotation cosine of at least 0.94. At
    rest means linear speed at most `rest_speed` (m/s) and angular speed at most `rest_spin` (rad/s): a
    part settled in its parent jitters below 1 mm/s and 0.03 rad/s, one still dropping after release
    moves at several cm/s.
    """

    child: str
    parent: str
    rel_pos: tuple[float, float, float]
    rel_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    symmetry: Symmetry = Symmetry.NONE
    pos_tol: float = 0.005
    rot_cos_tol: float = 0.94
    rest_speed: float = 0.01
    rest_spin: float = 0.1


@dataclass
class PartInfo:
    """What the scene description and `environment_state` say about a part."""

    name: str
    kind: str  # e.g. "peg", "leg", "tabletop", "fixture"
    movable: bool
    joints: list[dict] = field(default_factory=list)  # articulated parts (tabletop domains) list theirs


TASKS: dict[str, type[AssemblyTask]] = {}


def register_task(name: str, gym_name: str):
    """Class decorator: registers the task under `name` and its gym id `juicer/<gym_name>-v0`."""

    def wrap(cls: type[AssemblyTask]) -> type[AssemblyTask]:
        cls.name = name
        cls.gym_name = gym_name
        TASKS[name] = cls
        return cls

    return wrap


def get_task_class(name: str) -> type[AssemblyTask]:
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; choose one of: {', '.join(TASKS)}") from None


class AssemblyTask:
    """Base class: subclasses add their geometry in `build` and say where parts start in `initial_poses`."""

    name: ClassVar[str]
    gym_name: ClassVar[str]
    episode_seconds: ClassVar[float] = 20.0
    parts: ClassVar[list[PartInfo]] = []
    assemblies: ClassVar[list[Assembly]] = []

    def __init__(self, clearance: float = 0.0015):
        if not 0.0 < clearance < 0.01:
            raise ValueError(f"clearance must be in (0, 0.01) m, got {clearance}")
        self.clearance = clearance

    # ------------------------------------------------------------- language
    @property
    def description(self) -> str:
        return _LANGUAGE[self.name]["instruction"]

    # ------------------------------------------------------------- building
    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:
        raise NotImplementedError

    def initial_poses(
        self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Part name → (position, quaternion) in the world for a fresh episode."""
        raise NotImplementedError

    @property
    def movable_parts(self) -> list[str]:
        return [p.name for p in self.parts if p.movable]

    # ------------------------------------------------------------- task-side state
    def extra_state(self) -> np.ndarray:
        """Variables outside MuJoCo's state that the task keeps (a latch, a counter); none by default."""
        return np.zeros(0)

    def set_extra_state(self, values: np.ndarray) -> None:
        if values.size:
            raise ValueError(f"task {self.name!r} keeps no extra state, got {values.size} values")

    # ------------------------------------------------------------- success
    def assembled(self, model: mujoco.MjModel, data: mujoco.MjData, robot_geoms: np.ndarray) -> list[bool]:
        """One flag per assembly, in order: the child in place, untouched by the geoms flagged in
        `robot_geoms` (a boolean mask over the model's geoms) and at rest."""
        return [
            in_place(model, data, a)
            and at_rest(model, data, a)
            and not touches(model, data, a.child, robot_geoms)
            for a in self.assemblies
        ]

    def reset(self) -> None:
        """Called at every episode start (clear per-episode task-side variables)."""


def body_pose(model: mujoco.MjModel, data: mujoco.MjData, part: str) -> tuple[np.ndarray, np.ndarray]:
    body = data.body(PART_PREFIX + part)
    return body.xpos.copy(), body.xquat.copy()


def relative_pose(
    model: mujoco.MjModel, data: mujoco.MjData, child: str, parent: str
) -> tuple[np.ndarray, np.ndarray]:
    """Child pose expressed in the parent's frame."""
    import mujoco

    pc, qc = body_pose(model, data, child)
    pp, qp = body_pose(model, data, parent)
    qp_inv = np.zeros(4)
    mujoco.mju_negQuat(qp_inv, qp)
    rel_pos = np.zeros(3)
    mujoco.mju_rotVecQuat(rel_pos, pc - pp, qp_inv)
    rel_quat = np.zeros(4)
    mujoco.mju_mulQuat(rel_quat, qp_inv, qc)
    return rel_pos, rel_quat


def rotation_cosine(q_actual: np.ndarray, q_target: np.ndarray, symmetry: Symmetry) -> float:
    """Cosine of the rotation angle between two orientations, after discounting the part's symmetry."""
    import mujoco

    ra, rt = np.zeros(9), np.zeros(9)
    mujoco.mju_quat2Mat(ra, q_actual)
    mujoco.mju_quat2Mat(rt, q_target)
    ra, rt = ra.reshape(3, 3), rt.reshape(3, 3)
    if symmetry is Symmetry.AXIAL:
        return float(ra[:, 2] @ rt[:, 2])
    if symmetry is Symmetry.CYLINDER:
        return float(abs(ra[:, 2] @ rt[:, 2]))
    candidates = [0.0] if symmetry is Symmetry.NONE else [0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi]
    best = -1.0
    for yaw in candidates:
        c, s = np.cos(yaw), np.sin(yaw)
        rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        err = (rt @ rz).T @ ra
        best = max(best, (np.trace(err) - 1.0) / 2.0)
    return float(best)


def in_place(model: mujoco.MjModel, data: mujoco.MjData, a: Assembly) -> bool:
    """The child's pose relative to its parent is within the assembly's position and rotation tolerance."""
    rel_pos, rel_quat = relative_pose(model, data, a.child, a.parent)
    if np.any(np.abs(rel_pos - np.asarray(a.rel_pos)) > a.pos_tol):
        return False
    return rotation_cosine(rel_quat, np.asarray(a.rel_quat, float), a.symmetry) >= a.rot_cos_tol


def at_rest(model: mujoco.MjModel, data: mujoco.MjData, a: Assembly) -> bool:
    """The child's free joint moves slower than the assembly's rest speeds (a part without one is at rest)."""
    joint = model.body(PART_PREFIX + a.child).jntadr[0]
    if joint < 0:
        return True
    dof = model.jnt_dofadr[joint]
    velocity = data.qvel[dof : dof + 6]  # free joint: linear (world frame), then angular (body frame)
    return bool(np.linalg.norm(velocity[:3]) <= a.rest_speed and np.linalg.norm(velocity[3:]) <= a.rest_spin)


def touches(model: mujoco.MjModel, data: mujoco.MjData, part: str, geoms: np.ndarray) -> bool:
    """Whether any geom flagged in the boolean mask `geoms` is in contact with `part` (its body tree)."""
    root = model.body(PART_PREFIX + part).id
    ncon = data.ncon
    if ncon == 0:
        return False
    g1, g2 = data.contact.geom1[:ncon], data.contact.geom2[:ncon]
    on_part1 = model.body_rootid[model.geom_bodyid[g1]] == root
    on_part2 = model.body_rootid[model.geom_bodyid[g2]] == root
    return bool(np.any((on_part1 & geoms[g2]) | (on_part2 & geoms[g1])))


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def scatter(
    center: np.ndarray, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness
) -> tuple[np.ndarray, float]:
    """A position around `center` and a yaw offset, drawn at the given randomness level."""
    frac, yaw_deg = RANDOMNESS_SCALE[Randomness(randomness)]
    radius = frac * robot.workspace_radius * np.sqrt(rng.uniform())
    angle = rng.uniform(0, 2 * np.pi)
    offset = radius * np.array([np.cos(angle), np.sin(angle), 0.0])
    return np.asarray(center, float) + offset, float(np.deg2rad(rng.uniform(-yaw_deg, yaw_deg)))
