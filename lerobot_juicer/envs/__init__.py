"""MuJoCo simulation: robots, scenes, assembly tasks, exact state, and LeRobot's env config types.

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
