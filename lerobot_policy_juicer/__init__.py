"""Discovery module: LeRobot imports this by distribution name, and importing it registers our types.

Only the config modules are imported here (draccus needs the classes registered before it parses
`--policy.type` / `--env.type`); models, MuJoCo and renderers load when first used.
"""

from lerobot_juicer import register_all

register_all()
