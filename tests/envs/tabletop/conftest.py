import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.naming import ROBOT_PREFIX
from lerobot_juicer.envs.robots import GRIPPER_JOINT, GripperKind


def measure_jaw_opening(env) -> float:
    """Widest gap (m) between the fixed pad's inner face and the other pad's inner-face corners with the
    gripper at the top of its range, measured in a copy of the env's simulation."""
    m, d = env.model, mujoco.MjData(env.model)
    kind = env.robot.gripper.kind
    fixed, moving = (
        ("fixed_jaw", "moving_jaw") if kind is GripperKind.JAW else ("left_finger", "right_finger")
    )
    top = m.joint(ROBOT_PREFIX + GRIPPER_JOINT).range[1]
    for name in (GRIPPER_JOINT, "gripper_mirror"):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + name)
        if j >= 0:
            d.qpos[m.jnt_qposadr[j]] = top
    mujoco.mj_forward(m, d)
    f, g = m.geom(ROBOT_PREFIX + fixed).id, m.geom(ROBOT_PREFIX + moving).id
    half_f, half_g = m.geom_size[f], m.geom_size[g]
    across = d.geom_xmat[f].reshape(3, 3)[:, 1]  # pad box y: from the fixed pad toward the other
    if (d.geom_xpos[g] - d.geom_xpos[f]) @ across < 0:
        across = -across
    face = d.geom_xpos[f] + across * half_f[1]
    rot_g = d.geom_xmat[g].reshape(3, 3)
    inner = -np.sign(rot_g[:, 1] @ across) or -1.0
    corners = [
        d.geom_xpos[g] + rot_g @ np.array([sx * half_g[0], inner * half_g[1], sz * half_g[2]])
        for sx in (-1, 1)
        for sz in (-1, 1)
    ]
    return float(max((c - face) @ across for c in corners))


@pytest.fixture
def jaw_opening():
    return measure_jaw_opening
