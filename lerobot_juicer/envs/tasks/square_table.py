"""`square_table`: the four legs of `one_leg`'s table, each stood up and inserted into its socket at a
corner of the tabletop (FurnitureBench's square_table; the scene is `legged_table`'s with four legs).

The legs lie in a row along the arm's reach (parallel, 65 mm apart at low randomness: 46 mm across their
axes, room for the open jaws beside each); the far ones go into the far sockets and are
assembled first, so that a leg already standing is never between the arm and the socket it works on.
FurnitureSim accepts any leg in any hole; here each leg has its socket (leg_1 the far corner on the
fixture's side), which keeps one thread per leg end and socket instead of one per leg, socket and end.
"""

from __future__ import annotations

from lerobot_juicer.envs.tasks.base import register_task
from lerobot_juicer.envs.tasks.legged_table import LeggedTable

CORNER = 0.03  # m from the tabletop's centre to each socket, along both edges: 60 mm between sockets


@register_task("square_table", "SquareTable")
class SquareTable(LeggedTable):
    episode_seconds = 160.0
    screw_seconds = 120.0
    legs = {
        "leg_1": ((CORNER, CORNER), 1.5),
        "leg_2": ((CORNER, -CORNER), 0.5),
        "leg_3": ((-CORNER, CORNER), -0.5),
        "leg_4": ((-CORNER, -CORNER), -1.5),
    }
