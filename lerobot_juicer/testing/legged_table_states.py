"""Scenes of the legged tables (`one_leg`, `square_table`) set directly through `qpos`, for judging the
threads without running a robot.

`stand_leg_over_socket` stands a leg upright over its socket's mouth, `stand_over_mouth` any threaded part
over its thread's (round_table's, the lamp's); `simulate` runs raw physics substeps
(with the task's own per-substep dynamics, i.e. the threads' capture and release) while an optional push
and turn act on the leg.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from lerobot_juicer.envs.naming import PART_PREFIX
from lerobot_juicer.envs.tasks.legged_table import LEG_HALF_LENGTH, SOCKET_HEIGHT, TOP_HALF

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.tasks.screw import Thread


def stand_leg_over_socket(
    env: JuicerEnv, lift: float = 0.004, angle: float | None = 0.3, leg: str = "leg"
) -> None:
    """`leg` upright over its socket's mouth, `lift` above it, at rest, turned `angle` (rad) past where
    the thread starts: caught pitch · angle / 2π down (None: unthreaded, not turned)."""
    task = env.task_impl
    socket = task.legs[leg][0]
    top = env.data.body(PART_PREFIX + "tabletop")
    mouth = top.xpos + top.xmat.reshape(3, 3) @ np.array([*socket, TOP_HALF[2] + SOCKET_HEIGHT])
    heading = 0.0
    if angle is not None:
        bore = env.data.site(f"{task.socket_name(leg)}_-z/mouth").xmat.reshape(3, 3)
        x = np.cos(angle) * bore[:, 0] + np.sin(angle) * bore[:, 1]
        heading = np.arctan2(x[1], x[0])
    joint = env.model.joint(PART_PREFIX + leg)
    q, v = joint.qposadr[0], joint.dofadr[0]
    env.data.qpos[q : q + 7] = [
        *(mouth + [0, 0, lift + LEG_HALF_LENGTH]),
        np.cos(heading / 2),
        0,
        0,
        np.sin(heading / 2),
    ]
    env.data.qvel[v : v + 6] = 0
    mujoco.mj_forward(env.model, env.data)


def stand_over_mouth(env: JuicerEnv, thread: Thread, lift: float = 0.004, angle: float = 0.3) -> None:
    """The thread's male part upright over its mouth, its tip `lift` above it, turned `angle` past where
    the thread starts."""
    mouth = env.data.site(f"{thread.name}/mouth")
    bore = mouth.xmat.reshape(3, 3)
    x = np.cos(angle) * bore[:, 0] + np.sin(angle) * bore[:, 1]
    heading = np.arctan2(x[1], x[0])
    joint = env.model.joint(PART_PREFIX + thread.male)
    q, v = joint.qposadr[0], joint.dofadr[0]
    pos = mouth.xpos + [0, 0, lift + thread.tip]
    env.data.qpos[q : q + 7] = [*pos, np.cos(heading / 2), 0, 0, np.sin(heading / 2)]
    env.data.qvel[v : v + 6] = 0
    mujoco.mj_forward(env.model, env.data)


def simulate(
    env: JuicerEnv, seconds: float, torque: float = 0.0, push: float = 0.0, leg: str = "leg"
) -> None:
    """`seconds` of physics with `push` N down and `torque` N·m about the world's z on `leg`."""
    body = env.model.body(PART_PREFIX + leg).id
    for _ in range(int(seconds / env.model.opt.timestep)):
        env.data.xfrc_applied[body] = [0, 0, -push, 0, 0, torque]
        mujoco.mj_step(env.model, env.data)
        if env.task_impl.has_dynamics:
            env.task_impl.after_substep(env)
    env.data.xfrc_applied[body] = 0
