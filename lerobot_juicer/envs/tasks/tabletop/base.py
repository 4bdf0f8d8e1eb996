"""The language tabletop world: ScalingUp's five domains as `Task`s of the one env core.

Every domain is laid out in ScalingUp's frame (metres, a 0.85 m-reach arm at the origin, the table top
at z = 0) and scaled by `layout_scale(robot)`: 1 for the Panda, the arm's reach over the Panda's for the
low-cost arms, so that objects, distances and heights shrink together (masses with the cube). A task
lists its objects; its success is a list of state-API conditions (`conditions`), all of which must
hold, and its reward the share that does. An episode ends when a free object falls to the floor.
"""

from __future__ import annotations

from collections import defaultdict
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lerobot_juicer.envs.tasks.base import PART_PREFIX, TASKS, CameraPose, Evaluation, TableSpec, Task

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.robots import RobotSpec
    from lerobot_juicer.envs.state_api import EnvState

# ScalingUp's table top is at z = 0.05 in its frame: subtract it to put our table top at z = 0.
SOURCE_TABLE_TOP = 0.05
# ScalingUp's table: 0.583 × 1.165 m centred 0.4 m in front of the arm; ours also covers the arm's base
# and the drawer cabinet beside it (its back at y = 1.09).
TABLE_HALF_EXTENT = (0.45, 1.1)
TABLE_CENTER = (0.3, 0.0)
TABLE_THICKNESS = 0.05
FLOOR_DEPTH = 0.35
# The front camera, in our frame at scale 1 (see `TabletopTask.front_camera`).
FRONT_EYE, FRONT_TARGET, FRONT_FOVY = (1.5, 0.22, 1.3), (0.22, 0.22, 0.0), 52.0
# A free object whose origin is this far below the table top has fallen off.
DROP_DEPTH = 0.05


def layout_scale(robot: RobotSpec) -> float:
    """The factor the layout is scaled by for `robot`: its reach over the Panda's (1 for the Panda)."""
    from lerobot_juicer.envs.robot_catalog import get_robot

    return robot.reach / get_robot("panda").reach


def source_point(point, scale: float) -> np.ndarray:
    """A point given in ScalingUp's frame, in ours for a layout scaled by `scale`."""
    x, y, z = point
    return scale * np.array([x, y, z - SOURCE_TABLE_TOP])


class TabletopTask(Task):
    """A tabletop task: `build` adds the domain's objects at scale `self.scale`, `conditions` judges."""

    family: ClassVar[str] = "tabletop"
    domain: ClassVar[str]
    instruction: ClassVar[str]
    episode_seconds: ClassVar[float] = 100.0
    settle_seconds: ClassVar[float] = 0.5
    # Options the domain accepts (e.g. transport's `toy_split`); the env config passes only these.
    options: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **options):
        unknown = set(options) - set(self.options)
        if unknown:
            allowed = ", ".join(self.options) or "none"
            raise ValueError(f"task {self.name!r} takes options {allowed}; got {', '.join(sorted(unknown))}")
        self.scale = 1.0  # set by `build` for the robot in use

    @property
    def description(self) -> str:
        return self.instruction

    # ------------------------------------------------------------- scene
    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:
        self.scale = layout_scale(robot)
        self.build_objects(spec, self.scale)

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        raise NotImplementedError

    def table(self, robot: RobotSpec) -> TableSpec:
        s = layout_scale(robot)
        return TableSpec(
            half_extent=(s * TABLE_HALF_EXTENT[0], s * TABLE_HALF_EXTENT[1]),
            center=(s * TABLE_CENTER[0], s * TABLE_CENTER[1]),
            thickness=s * TABLE_THICKNESS,
            floor_depth=s * FLOOR_DEPTH,
        )

    def front_camera(self, robot: RobotSpec) -> CameraPose:
        """ScalingUp's `front` view direction (from across the table, looking back at the arm), set back
        and widened so that a square image holds the whole layout, the cabinet beside the arm included."""
        s = layout_scale(robot)
        return CameraPose(
            eye=tuple(s * np.array(FRONT_EYE)), target=tuple(s * np.array(FRONT_TARGET)), fovy=FRONT_FOVY
        )

    # ------------------------------------------------------------- judging
    def conditions(self, state: EnvState) -> list[bool]:
        """The task's success conditions on a state snapshot; success is all of them."""
        raise NotImplementedError

    def evaluate(self, env: JuicerEnv) -> Evaluation:
        met = self.conditions(env.state())
        return Evaluation(
            success=all(met),
            reward=sum(met) / len(met),
            info={"conditions_met": int(sum(met)), "n_conditions": len(met)},
        )

    def failure(self, env: JuicerEnv) -> str | None:
        floor = -DROP_DEPTH * self.scale
        for part in self.movable_parts:
            if env.data.body(PART_PREFIX + part).xpos[2] < floor:
                return f"the {part.replace('_', ' ')} fell off the table"
        return None

    # ------------------------------------------------------------- observations
    @classmethod
    def environment_state_names(cls) -> list[str]:
        """Every object's pose, then every articulation's joint position."""
        return super().environment_state_names() + [f"{j}.pos" for p in cls.parts for j in p.joints]

    def environment_state(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        joints = [data.joint(PART_PREFIX + j).qpos[0] for p in self.parts for j in p.joints]
        return np.concatenate([super().environment_state(model, data), np.asarray(joints, float)])


def domains() -> dict[str, list[str]]:
    """Domain name → its task names, in registration order."""
    out: dict[str, list[str]] = defaultdict(list)
    for name, cls in TASKS.items():
        if cls.family == "tabletop":
            out[cls.domain].append(name)
    return dict(out)


def domain_tasks(spec: str) -> list[str]:
    """The tasks a comma-separated list of domains and task names stands for (LeRobot's multi-suite
    `--env.task` syntax, plus single tasks): a domain's tasks in registration order, each task once,
    first mention first."""
    known = domains()
    names = [d.strip() for d in spec.split(",") if d.strip()]
    if not names:
        raise ValueError(f"no domain given; choose from: {', '.join(known)}")
    tasks: list[str] = []
    for name in names:
        if name in known:
            tasks += known[name]
        elif any(name in members for members in known.values()):
            tasks.append(name)
        else:
            raise ValueError(
                f"unknown tabletop domain or task {name!r}; choose from: {', '.join(known)} "
                f"or a task: {', '.join(t for members in known.values() for t in members)}"
            )
    return list(dict.fromkeys(tasks))
