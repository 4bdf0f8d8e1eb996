"""States of the tabletop tasks with known answers, for judging a success check without running a robot.

`truth_states(env)` edits the env's current (reset) scene by placing objects and setting joints through
`qpos`, lets the physics settle (raw MuJoCo steps, the robot holding its command), snapshots the state
and restores the scene. Per domain: the solved state and near misses that differ from it in one
condition (the block in another catapult box, the object in the open drawer or in another drawer, the
mailbox with its lid open or its flag down). What each state's answer is comes from the caller's check;
the near misses are chosen so that a check missing one condition of the task disagrees on some state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from lerobot_juicer.envs.naming import PART_PREFIX
from lerobot_juicer.envs.tasks.tabletop import drawer as dr
from lerobot_juicer.envs.tasks.tabletop import mailbox as mb

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.state_api import EnvState

STATE_BUILDERS: dict[str, Callable[[JuicerEnv], list[tuple[str, EnvState]]]] = {}


def register_states(domain: str):
    def wrap(builder):
        STATE_BUILDERS[domain] = builder
        return builder

    return wrap


def truth_states(env: JuicerEnv) -> list[tuple[str, EnvState]]:
    """(label, state) of the env's reset scene and of the edited scenes of its domain; `env` is left
    as it was."""
    domain = env.task_impl.domain
    if domain not in STATE_BUILDERS:
        raise ValueError(f"no truth states for domain {domain!r}; choose one of: {', '.join(STATE_BUILDERS)}")
    saved = env.get_state()
    out = [("reset", env.state())]
    try:
        for label, state in STATE_BUILDERS[domain](env):
            out.append((label, state))
    finally:
        env.set_state(saved)
    return out


# ---------------------------------------------------------------- editing the scene
def scale(env: JuicerEnv) -> float:
    return float(getattr(env.task_impl, "scale", 1.0))


def free_qpos(env: JuicerEnv, name: str) -> int:
    """qpos address of the free joint of object `name` (body name, underscores)."""
    return int(env.model.jnt_qposadr[env.model.body(PART_PREFIX + name).jntadr[0]])


def place(env: JuicerEnv, name: str, position, quat=None) -> None:
    adr = free_qpos(env, name)
    env.data.qpos[adr : adr + 3] = position
    if quat is not None:
        env.data.qpos[adr + 3 : adr + 7] = quat
    mujoco.mj_forward(env.model, env.data)


def set_joint(env: JuicerEnv, joint: str, value: float) -> None:
    env.data.qpos[env.model.joint(PART_PREFIX + joint).qposadr[0]] = value
    mujoco.mj_forward(env.model, env.data)


def settle(env: JuicerEnv, seconds: float) -> EnvState:
    """Zero the velocities, step the physics for `seconds` and return the state."""
    env.data.qvel[:] = 0.0
    mujoco.mj_step(env.model, env.data, nstep=max(1, int(round(seconds / env.model.opt.timestep))))
    mujoco.mj_forward(env.model, env.data)
    return env.state()


def drop_into(env: JuicerEnv, obj: str, container: str) -> None:
    """The object (state-API name) held just above the container's centre, to fall in."""
    state = env.state()
    lo, hi = state.link(container).aabb
    o_lo, _ = state.link(obj).aabb
    origin = state.link(obj).position
    z = hi[2] + (origin[2] - o_lo[2]) + 0.01 * scale(env)
    place(env, obj.replace(" ", "_"), [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, z])


def _states(env: JuicerEnv, edits: dict[str, Callable[[], None]], seconds: float = 1.0):
    """(label, settled state) after each edit, every edit made on the scene as it is now."""
    reset, out = env.get_state(), []
    for label, edit in edits.items():
        env.set_state(reset)
        edit()
        out.append((label, settle(env, seconds)))
    return out


# ---------------------------------------------------------------- domains
@register_states("balance")
def _balance(env: JuicerEnv):
    def on_block():
        state = env.state()
        _, hi = state.link("red block").aabb
        lo_b, _ = state.link("school bus toy").aabb
        origin = state.link("school bus toy").position
        top = state.link("red block").position
        place(env, "school_bus_toy", [top[0], top[1], hi[2] + origin[2] - lo_b[2] + 1e-4], [1, 0, 0, 0])

    return _states(env, {"bus on the block": on_block}, 0.5)


@register_states("catapult")
def _catapult(env: JuicerEnv):
    from lerobot_juicer.envs.tasks.tabletop.catapult import BOXES

    return _states(
        env,
        {
            f"block in the {box} box": (lambda b=box: drop_into(env, "yellow block", f"{b} box"))
            for box in BOXES
        },
    )


@register_states("transport")
def _transport(env: JuicerEnv):
    return _states(
        env,
        {
            f"toy in the {side} bin": (lambda s=side: drop_into(env, "toy", f"{s} bin"))
            for side in ("left", "right")
        },
    )


MAIL_LID, MAIL_FLAG = "mailbox/mailbox_lid_hinge", "mailbox/flag_hinge"


def _package_inside(env: JuicerEnv) -> None:
    """The package standing on the mailbox floor, yawed to fit its opening."""
    floor = env.data.body(PART_PREFIX + "mailbox").xpos
    yaw = -0.4  # undoes the mailbox's 0.4 rad yaw
    place(
        env,
        "amazon_package",
        floor + [0.0, 0.0, 0.101 * scale(env)],
        [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)],
    )


@register_states("mailbox")
def _mailbox(env: JuicerEnv):
    def mail(lid: float, flag: float, inside: bool = True):
        def edit():
            set_joint(env, MAIL_LID, lid)
            set_joint(env, MAIL_FLAG, flag)
            if inside:
                _package_inside(env)

        return edit

    shut, up = mb.LID_RANGE[0], mb.FLAG_RANGE[1]
    return _states(
        env,
        {
            "package in, lid shut, flag up": mail(shut, up),
            "package in, lid open, flag up": mail(mb.LID_RANGE[1], up),
            "package in, lid shut, flag down": mail(shut, mb.FLAG_RANGE[0]),
            "package out, lid shut, flag up": mail(shut, up, inside=False),
        },
        0.5,
    )


def _frame_quat(x, z) -> np.ndarray:
    """The rotation taking the object's x and z axes onto `x` and `z` (drawer frame)."""
    x, z = np.asarray(x, float), np.asarray(z, float)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, np.cross(z, x), z]).ravel())
    return quat


# Lying poses in the drawer frame (long side along the drawer's width) and their half-heights (m, scale 1).
LYING = {
    "vitamin_bottle": (_frame_quat((1, 0, 0), (0, 1, 0)), 0.031),
    "purple_pencilcase": (_frame_quat((0, 1, 0), (0, 0, 1)), 0.0355),
    "crayon_box": (_frame_quat((0, 1, 0), (1, 0, 0)), 0.0105),
    "horse_toy": (_frame_quat((0, 1, 0), (1, 0, 0)), 0.023),
}
DRAWER_FLOOR = -0.052 + 0.008  # the drawer floor's top in the drawer's frame (m, scale 1)


def _in_drawer(env: JuicerEnv, obj: str, level: str, shut: bool) -> None:
    """The object lying on the floor of the fully opened drawer, settled; with `shut` the drawer is then
    closed carrying the object along."""
    joint = env.model.joint(f"{PART_PREFIX}drawer/{level}_drawer_slide")
    env.data.qpos[joint.qposadr[0]] = joint.range[1]
    mujoco.mj_forward(env.model, env.data)
    body = env.data.body(f"{PART_PREFIX}drawer/{level}_drawer")
    rotation = body.xmat.reshape(3, 3)
    quat_local, half = LYING[obj]
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, body.xquat, quat_local)
    lift = scale(env) * np.array([0.0, 0.0, DRAWER_FLOOR + half + 0.002])
    place(env, obj, body.xpos + rotation @ lift, quat)
    settle(env, 0.5)
    if shut:
        adr = free_qpos(env, obj)
        env.data.qpos[adr : adr + 3] -= rotation[:, 0] * env.data.qpos[joint.qposadr[0]]
        env.data.qpos[joint.qposadr[0]] = 0.0
        mujoco.mj_forward(env.model, env.data)


@register_states("drawer")
def _drawer(env: JuicerEnv):
    obj, level = env.task_impl.target, env.task_impl.drawer
    other = next(d for d in dr.DRAWERS if d != level)
    return _states(
        env,
        {
            f"in the shut {level} drawer": lambda: _in_drawer(env, obj, level, True),
            f"in the open {level} drawer": lambda: _in_drawer(env, obj, level, False),
            f"in the shut {other} drawer": lambda: _in_drawer(env, obj, other, True),
        },
        0.3,
    )
