"""The world an episode runs in: table, light, cameras, the robot attached, the task's parts added.

Built as an MjSpec so that robots and tasks stay separate models composed with `attach` (the robot
under the `robot/` prefix), and so that image sizes, shadows and the physics step are settings,
not edits to XML files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.naming import ROBOT_PREFIX
from lerobot_juicer.envs.robots import RobotSpec, look_at_quat, robot_model_spec

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.tasks.base import TableSpec, Task

CAMERAS = ("front", "wrist")


@dataclass(frozen=True)
class SceneOptions:
    """Rendering and physics settings that shape the compiled model."""

    image_size: tuple[int, int] = (224, 224)  # (height, width) of every camera
    shadows: bool = False  # shadow maps cost a CPU renderer most of its frame time
    reflections: bool = False
    physics_dt: float = 0.002  # target physics step; adjusted so that steps divide the control period
    # MuJoCo's no-slip pass after each solve: without it a part squeezed between two jaws creeps through
    # them (soft-contact slip), and a 5-DoF arm's leg turned upright landed on the socket's rim.
    noslip_iterations: int = 3
    fps: int = 30
    robot_model: str | None = None  # path of an MJCF replacing the built-in arm (see load_robot_model)

    @property
    def n_substeps(self) -> int:
        return max(1, round(1.0 / (self.fps * self.physics_dt)))

    @property
    def timestep(self) -> float:
        return 1.0 / (self.fps * self.n_substeps)


def build_scene(robot: RobotSpec, task: Task, options: SceneOptions) -> mujoco.MjSpec:
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = f"{task.name}_{robot.name}"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = options.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.noslip_iterations = options.noslip_iterations
    h, w = options.image_size
    spec.visual.global_.offheight = max(h, 480)
    spec.visual.global_.offwidth = max(w, 640)
    spec.visual.quality.shadowsize = 2048 if options.shadows else 0
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]

    grid = spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=256,
        height=256,
        rgb1=[0.72, 0.66, 0.58],
        rgb2=[0.66, 0.6, 0.52],
    )
    del grid
    table = spec.add_material(name="table", reflectance=0.2 if options.reflections else 0.0)
    table.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    table.texrepeat = [8, 8]
    size = 1.5 * robot.reach
    table_spec = task.table(robot)
    if table_spec is None:
        spec.worldbody.add_geom(
            name="table",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[size, size, 0.05],
            material="table",
            friction=[1.0, 0.005, 0.0001],
        )
    else:
        _add_table(spec, table_spec)
    spec.worldbody.add_light(
        name="key",
        pos=[robot.workspace_center[0], -0.5 * size, 1.5 * size],
        dir=list(-np.array([0, -0.5, 1.5]) / np.linalg.norm([0, -0.5, 1.5])),
        diffuse=[0.7, 0.7, 0.7],
        castshadow=options.shadows,
    )
    camera = task.front_camera(robot)
    spec.worldbody.add_camera(
        name="front",
        pos=list(camera.eye),
        quat=list(look_at_quat(np.asarray(camera.eye), np.asarray(camera.target), [0, 0, 1])),
        fovy=camera.fovy,
    )

    frame = spec.worldbody.add_frame(name="robot_mount")
    spec.attach(robot_model_spec(robot, options.robot_model), prefix=ROBOT_PREFIX, frame=frame)
    task.build(spec, robot)
    task.build_mechanisms(spec)
    if not options.shadows:
        for geom in spec.geoms:
            geom.castshadow = False
    return spec


def _add_table(spec: mujoco.MjSpec, table: TableSpec) -> None:
    """A finite table (an object, `part/table`, so predicates can name it) over a floor objects can fall to."""
    import mujoco

    from lerobot_juicer.envs.tasks.base import PART_PREFIX

    hx, hy = table.half_extent
    body = spec.worldbody.add_body(name=PART_PREFIX + "table", pos=[*table.center, -table.thickness / 2])
    body.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, table.thickness / 2],
        material="table",
        friction=[1.0, 0.005, 0.0001],
    )
    floor = spec.add_material(name="floor", rgba=[0.35, 0.37, 0.4, 1])
    del floor
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[0, 0, -table.floor_depth],
        size=[4 * hx, 4 * hy, 0.05],
        material="floor",
    )
