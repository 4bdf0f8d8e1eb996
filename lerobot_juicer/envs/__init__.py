"""MuJoCo simulation: robots, scenes, assembly and tabletop tasks, exact state, the state API, and LeRobot's env config types.

Importing this package registers the gym ids (`juicer/<Task>-v0`) without importing MuJoCo: entry
points are strings resolved by `gym.make`.
"""

import os
import sys

# Headless by default on Linux servers: MuJoCo reads MUJOCO_GL once, when it is first imported.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_juicer.envs.registration import register_gym_envs  # noqa: E402

register_gym_envs()

# The state API success checks, LLM prompts and the sandbox speak (light: numpy only).
from lerobot_juicer.envs.state_api import (  # noqa: E402
    CONTAINMENT,
    EnvState,
    check_activated,
    check_closed,
    check_contact,
    check_deactivated,
    check_inside,
    check_on_top_of,
    check_opened,
    scene_tree,
    snapshot,
)

__all__ = [
    "CONTAINMENT",
    "EnvState",
    "check_activated",
    "check_closed",
    "check_contact",
    "check_deactivated",
    "check_inside",
    "check_on_top_of",
    "check_opened",
    "scene_tree",
    "snapshot",
]
