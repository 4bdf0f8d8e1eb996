"""MuJoCo simulation: robots, scenes, assembly tasks, exact state, and LeRobot's env config types.

Importing this package registers the gym ids (`juicer/<Task>-v0`) without importing MuJoCo: entry
points are strings resolved by `gym.make`.
"""

from lerobot_juicer.envs.registration import register_gym_envs

register_gym_envs()
