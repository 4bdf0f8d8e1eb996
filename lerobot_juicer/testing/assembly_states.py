"""Assembly scenes set directly through `qpos`, for judging the success check and the experts without
running a robot: a part put at (or near) its assembled pose on its parent."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from lerobot_juicer.envs.naming import PART_PREFIX

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.tasks.assembly import Assembly


def put_at_assembled_pose(
    env: JuicerEnv, assembly: Assembly, offset=(0, 0, 0), rot_about_x_deg: float = 0.0
) -> dict:
    """The child at its assembled pose on the parent, moved by `offset` (parent frame, m) and turned
    `rot_about_x_deg` about its own x axis, at rest; returns the env's info there."""
    parent_pos, parent_quat = env.part_poses()[assembly.parent]
    rel = np.zeros(3)
    mujoco.mju_rotVecQuat(rel, np.asarray(assembly.rel_pos) + offset, parent_quat)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, parent_quat, np.asarray(assembly.rel_quat, float))
    half = np.deg2rad(rot_about_x_deg) / 2
    tilted = np.zeros(4)
    mujoco.mju_mulQuat(tilted, quat, np.array([np.cos(half), np.sin(half), 0, 0]))
    joint = env.model.joint(PART_PREFIX + assembly.child)
    adr, dof = joint.qposadr[0], joint.dofadr[0]
    env.data.qpos[adr : adr + 3] = parent_pos + rel
    env.data.qpos[adr + 3 : adr + 7] = tilted
    env.data.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(env.model, env.data)
    return env.info()
