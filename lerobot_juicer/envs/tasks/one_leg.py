"""`one_leg`: grasp a table leg lying on the table, stand it up and insert it into the tabletop socket
(FurnitureBench's one_leg; the scene is `legged_table`'s with one leg)."""

from __future__ import annotations

from lerobot_juicer.envs.tasks.base import register_task
from lerobot_juicer.envs.tasks.legged_table import LeggedTable

SOCKET_AT = (0.022, 0.022)  # socket centre on the tabletop, from its centre


@register_task("one_leg", "OneLeg")
class OneLeg(LeggedTable):
    episode_seconds = 40.0
    screw_seconds = 30.0
    legs = {"leg": (SOCKET_AT, 0.0)}
