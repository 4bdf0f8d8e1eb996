"""The task layer every env runs on: which objects a task adds, where they start, when it is solved.

`JuicerEnv` owns robots, scene composition, cameras, exact state, rendering and randomization; a task
only lists its objects and answers a few questions about the running simulation (`evaluate`,
`failure`, `after_substep`). Assembly tasks (`tasks/assembly.py`) and the language tabletop domains
(`envs/tabletop/`) are both `Task`s in one registry, told apart by `family`.

Objects are body trees named `part/<object>` (children `part/<object>/<link>`): the state API, the
experts' collision checks and `environment_state` all find them by that prefix.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from lerobot_juicer.envs.naming import PART_PREFIX

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.robots import RobotSpec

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


@dataclass
class PartInfo:
    """What the scene description and `environment_state` say about an object."""

    name: str
    kind: str  # e.g. "peg", "leg", "tabletop", "fixture", "drawer"
    movable: bool
    joints: list[dict] = field(default_factory=list)  # articulated objects list theirs


@dataclass(frozen=True)
class Evaluation:
    """A task's verdict on the current state: solved or not, a reward in [0, 1] (the share of the
    task's conditions that hold, so evaluation rewards say how far an episode got) and task figures
    that go into `info` (e.g. `parts_assembled`)."""

    success: bool
    reward: float
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TableSpec:
    """A table of finite size (top at z = 0, centred at `center`) over a floor `floor_depth` below it,
    so that objects can fall off. Tasks without one stand on an infinite plane."""

    half_extent: tuple[float, float]
    center: tuple[float, float]
    thickness: float
    floor_depth: float


@dataclass(frozen=True)
class CameraPose:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fovy: float = 60.0


TASKS: dict[str, type[Task]] = {}


def register_task(name: str, gym_name: str):
    """Class decorator: registers the task under `name` and its gym id `juicer/<gym_name>-v0`."""

    def wrap(cls: type[Task]) -> type[Task]:
        cls.name = name
        cls.gym_name = gym_name
        TASKS[name] = cls
        return cls

    return wrap


def tasks_of(family: str) -> list[str]:
    return [name for name, cls in TASKS.items() if cls.family == family]


def get_task_class(name: str, family: str | None = None) -> type[Task]:
    choices = list(TASKS) if family is None else tasks_of(family)
    if name not in choices:
        raise ValueError(f"unknown task {name!r}; choose one of: {', '.join(choices)}")
    return TASKS[name]


class Task:
    """Base class of every task. Subclasses add their geometry in `build`, say where objects start in
    `initial_poses` and judge the state in `evaluate`."""

    name: ClassVar[str]
    gym_name: ClassVar[str]
    family: ClassVar[str] = "assembly"
    episode_seconds: ClassVar[float] = 20.0
    # Physics time simulated after the layout is placed (objects dropped onto the table come to rest);
    # the episode clock starts after it.
    settle_seconds: ClassVar[float] = 0.0
    parts: ClassVar[list[PartInfo]] = []
    # Whether `after_substep` does anything: the env skips the call per physics step when not.
    has_dynamics: ClassVar[bool] = False

    @classmethod
    def time_limit(cls, **_options) -> float:
        """The episode's time limit (s) for these task options."""
        return cls.episode_seconds

    def __init__(self, **options):
        if options:
            raise ValueError(f"task {self.name!r} takes no options, got {', '.join(options)}")

    # ------------------------------------------------------------- language
    @property
    def description(self) -> str:
        return _LANGUAGE[self.name]["instruction"]

    # ------------------------------------------------------------- building
    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:
        raise NotImplementedError

    def build_mechanisms(self, spec: mujoco.MjSpec) -> None:
        """Joints and equalities that act between parts (screw threads), added once every part and the
        robot are in the spec; none by default."""

    def bind(self, model: mujoco.MjModel) -> None:
        """Called once with the compiled scene, before the first reset: a task that switches model fields
        per episode (transport's toy) keeps the model here."""

    def table(self, robot: RobotSpec) -> TableSpec | None:
        return None

    def front_camera(self, robot: RobotSpec) -> CameraPose:
        """A camera facing the robot across the workspace, scaled to the arm's size."""
        cx, cy = robot.workspace_center
        scale = robot.reach
        return CameraPose(eye=(cx + 0.8 * scale, cy, 0.6 * scale), target=(cx - 0.1 * scale, cy, 0.2 * scale))

    def initial_poses(
        self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Object name → (position, quaternion) in the world for a fresh episode."""
        raise NotImplementedError

    def layout_ok(self, env: JuicerEnv) -> bool:
        """Whether a drawn layout is usable (checked after placing and settling); redrawn when not."""
        return True

    @property
    def movable_parts(self) -> list[str]:
        return [p.name for p in self.parts if p.movable]

    def turned_deg(self, part: str, q: np.ndarray, q_ref: np.ndarray) -> float:
        """How far `part` at orientation `q` (w, x, y, z) is turned from `q_ref`, in degrees. Tasks whose
        parts look the same under some turns discount those turns."""
        return float(np.rad2deg(2.0 * np.arccos(min(1.0, abs(float(np.dot(q, q_ref)))))))

    # ------------------------------------------------------------- running
    def evaluate(self, env: JuicerEnv) -> Evaluation:
        raise NotImplementedError

    def unmet(self, env: JuicerEnv) -> list[str]:
        """The task's conditions that do not hold now, each in words with its measure; empty when solved.

        This default names only the task's figures; tasks with named conditions say which one fails."""
        evaluation = self.evaluate(env)
        if evaluation.success:
            return []
        figures = ", ".join(f"{k}={v}" for k, v in evaluation.info.items()) or "no figures"
        return [f"not solved ({figures}, reward {evaluation.reward:.2f})"]

    def describe(self, env: JuicerEnv) -> dict[str, Any]:
        """Task-specific entries of `JuicerEnv.scene_description` (e.g. which assemblies are done)."""
        return {}

    def failure(self, env: JuicerEnv) -> str | None:
        """Why the episode cannot go on (an object fell to the floor), or None."""
        return None

    def after_substep(self, env: JuicerEnv) -> None:
        """Task mechanics run after every physics step (a latch released by a button); see `has_dynamics`."""

    def reset(self) -> None:
        """Called at every episode start (clear per-episode task-side variables)."""

    # ------------------------------------------------------------- observations
    @classmethod
    def environment_state_names(cls) -> list[str]:
        """Names of `environment_state`: every object's pose (position, quaternion)."""
        return [f"{p.name}.{c}" for p in cls.parts for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]

    def environment_state(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        return np.concatenate([np.concatenate(body_pose(model, data, p.name)) for p in self.parts])

    # ------------------------------------------------------------- task-side state
    def extra_state(self) -> np.ndarray:
        """Variables outside MuJoCo's state that the task keeps (a timer, a chosen shape); none by default."""
        return np.zeros(0)

    def set_extra_state(self, values: np.ndarray) -> None:
        if values.size:
            raise ValueError(f"task {self.name!r} keeps no extra state, got {values.size} values")


def body_pose(model: mujoco.MjModel, data: mujoco.MjData, part: str) -> tuple[np.ndarray, np.ndarray]:
    body = data.body(PART_PREFIX + part)
    return body.xpos.copy(), body.xquat.copy()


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
