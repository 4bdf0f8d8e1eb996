"""Name prefixes of the composed scene, shared by the env, the tasks, the state API and the experts.

Objects are body trees `part/<object>` (links `part/<object>/<link>`, joints `part/<...>`); the arm
and its gripper live under `robot/`. Everything else (world geoms, the floor) is neither.
"""

PART_PREFIX = "part/"
ROBOT_PREFIX = "robot/"
