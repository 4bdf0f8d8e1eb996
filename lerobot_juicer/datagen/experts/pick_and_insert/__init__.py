"""The pick-and-insert expert, one module per phase a demonstrator would name: `grasp` (which grasp, the
pick and lift), `carry` (placements and the transport), `align` (re-aiming over the parent), `insert`
(straight in) and `release` (let go and back away); `workspace` holds what every phase plans with,
`expert` runs the phases in order and `registry` maps each task to its settings.

Every built-in task is "pick the child part of an assembly and insert it into its parent", so one expert
does the work and the registry holds each task's settings (a lying leg is grasped across its diameter,
deep at its axis; a standing peg from above).
"""

from lerobot_juicer.datagen.experts.pick_and_insert.expert import PickAndInsertExpert
from lerobot_juicer.datagen.experts.pick_and_insert.registry import (
    EXPERTS,
    GRASP_CHOICES,
    TASK_CONFIGS,
    make_expert,
    register_expert,
)
from lerobot_juicer.datagen.experts.pick_and_insert.workspace import ExpertConfig

__all__ = [
    "EXPERTS",
    "GRASP_CHOICES",
    "TASK_CONFIGS",
    "ExpertConfig",
    "PickAndInsertExpert",
    "make_expert",
    "register_expert",
]
