"""`balance`: put the school bus toy on the red block (ScalingUp's bus balance).

The block is a fixed 4 cm cube; the bus (GSO's school bus, 0.048 × 0.147 × 0.057 m at ScalingUp's
scale 1.5) is a box of that size on visual wheels, 0.1 kg, dropped above the table with a
rotation drawn uniformly on SO(3) and left to settle. Success: the bus rests on the block, the mean
contact normal within 8° of vertical (`check_on_top_of`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.state_api import check_on_top_of
from lerobot_juicer.envs.tasks.base import PartInfo, Randomness, register_task
from lerobot_juicer.envs.tasks.tabletop.base import TabletopTask, source_point
from lerobot_juicer.envs.tasks.tabletop.objects import add_object, add_primitive

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec
    from lerobot_juicer.envs.state_api import EnvState

BLOCK_HALF = 0.02
BUS_HALF = (0.024, 0.0735, 0.0285)
BUS_MASS = 0.1
BLOCK_AT = (0.4, 0.3)
BUS_DROP_AT = (0.4, 0.0, 0.1)
# Planar spread of the drop point per randomness level (ScalingUp drops from one fixed point: low).
DROP_SPREAD = {Randomness.LOW: 0.0, Randomness.MED: 0.05, Randomness.HIGH: 0.1}


@register_task("balance", "TabletopBalance")
class Balance(TabletopTask):
    domain = "balance"
    instruction = "balance the bus on the block"
    episode_seconds = 100.0
    settle_seconds = 1.0
    parts = [
        PartInfo("school_bus_toy", "toy", movable=True),
        PartInfo("red_block", "block", movable=False),
    ]

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        block = add_object(spec, "red_block", free=False)
        add_primitive(block, "box", [BLOCK_HALF] * 3, scale, rgba=(0.85, 0.15, 0.15, 1))
        bus = add_object(spec, "school_bus_toy", free=True)
        add_primitive(bus, "box", BUS_HALF, scale, mass=BUS_MASS, rgba=(0.95, 0.75, 0.1, 1))
        for y in (-0.045, 0.045):  # two axles of visual wheels across the bus's width (its x axis)
            add_primitive(
                bus,
                "cylinder",
                (0.012, 0.026),
                scale,
                pos=(0.0, y, -BUS_HALF[2]),
                quat=(np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0),
                rgba=(0.1, 0.1, 0.1, 1),
                collides=False,
            )

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        from lerobot_juicer.transforms import random_quat

        s = self.scale
        block = source_point((*BLOCK_AT, 0.05 + BLOCK_HALF), s)
        spread = DROP_SPREAD[Randomness(randomness)]
        drop = np.asarray(BUS_DROP_AT, float)
        drop[:2] += rng.uniform(-spread, spread, 2)
        return {
            "red_block": (block, np.array([1.0, 0, 0, 0])),
            "school_bus_toy": (source_point(drop + [0, 0, 0.05], s), random_quat(rng)),
        }

    def conditions(self, state: EnvState) -> list[bool]:
        return [check_on_top_of(state, "school bus toy", "red block")]
