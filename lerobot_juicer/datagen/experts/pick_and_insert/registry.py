"""One registry entry per task: the expert that performs it and the settings that differ per task."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.expert import PickAndInsertExpert
from lerobot_juicer.datagen.experts.pick_and_insert.sequence import AssemblySequenceExpert
from lerobot_juicer.datagen.experts.pick_and_insert.workspace import ExpertConfig
from lerobot_juicer.datagen.experts.primitives.grasp import GraspConfig
from lerobot_juicer.datagen.experts.primitives.placement import PlacementConfig
from lerobot_juicer.datagen.recording.episode import Expert
from lerobot_juicer.envs.tasks.lamp import FINIAL

GRASP_CHOICES = ("canonical", "random")
EXPERTS: dict[str, Callable[[ExpertConfig], Expert]] = {}
TASK_CONFIGS: dict[str, ExpertConfig] = {}


def register_expert(task: str, config: ExpertConfig | None = None):
    """Decorator: `factory(config) -> Expert` becomes the expert of `task`, with its default config."""

    def wrap(factory: Callable[[ExpertConfig], Expert]) -> Callable[[ExpertConfig], Expert]:
        EXPERTS[task] = factory
        TASK_CONFIGS[task] = config or ExpertConfig()
        return factory

    return wrap


# The standing peg: held near its top, so that the fingers stay above the hole's walls when it is in.
TOP_GRASP = GraspConfig(depth=(0.1, 0.25), tcp_setback=(0.15, 0.35))
register_expert("peg_in_hole", ExpertConfig(grasp=TOP_GRASP))(PickAndInsertExpert)
# The lying leg: contacts at its axis height (deep), across the diameter; little approach tilt so the
# fingers straddle it from above; low so the fingertips stay clear of the table.
ONE_LEG = ExpertConfig(
    grasp=GraspConfig(depth=(0.42, 0.5), max_tilt=np.deg2rad(45.0), n_points=2500),
    # Released with its foot inside the socket ring: the small arms cannot hold a leg upright low enough
    # to push it all the way down.
    placement=PlacementConfig(release_height=0.008),
    # Re-aimed with its foot just above the socket's rim: the leg turns a few degrees more in the jaws
    # on the way down from the pre-place pose, enough to land on the rim.
    reaim_heights=(0.01,),
    max_grasps=40,
)
register_expert("one_leg", ONE_LEG)(PickAndInsertExpert)
# The same legs, one after another.
register_expert("square_table", ONE_LEG)(AssemblySequenceExpert)
# The leg as one_leg's, re-aimed with its stud's tip as far above the taller hub's mouth as one_leg's
# foot is above its socket's rim; then the base standing on its stud, held by its knob as the peg is.
register_expert("round_table", ONE_LEG)(
    partial(
        AssemblySequenceExpert,
        parts={
            "leg": {
                "reaim_heights": (0.018,),
                "placement": replace(ONE_LEG.placement, pivot_at_leading_end=True),
                # The stud's tip is 5 cm below where the leg is held: half a degree in the jaws is 0.4 mm
                # there, half the hub's play.
                "replan_tolerance": (0.0005, np.deg2rad(0.5)),
            },
            # Lowered from 2 cm above the leg (its stud's tip 8 mm over the socket): held up by its knob
            # over a standing leg, a 5-DoF arm has little height to spare.
            "base": {
                "grasp": TOP_GRASP,
                "placement": PlacementConfig(approach_distance=0.02),
                "reaim_heights": (),
            },
        },
    )
)

# The bulb stood up stud down as round_table's leg (its stud's tip 1.8 cm from where it is held); then the
# shade held by its finial as the base by its knob, let go just over the cap's rim, where it settles.
register_expert("lamp", ONE_LEG)(
    partial(
        AssemblySequenceExpert,
        parts={
            "bulb": {
                "reaim_heights": (0.01,),
                # Let go with its stud nearly home: the glass is heavier than the stud, and a bulb let go
                # 8 mm up (a leg's height) toppled onto the cap's rim at 18°, within the 5 mm, 20° rule.
                "placement": replace(ONE_LEG.placement, release_height=0.002, pivot_at_leading_end=True),
            },
            "shade": {
                "grasp": replace(TOP_GRASP, handle=FINIAL),
                "placement": PlacementConfig(approach_distance=0.01, release_height=0.01),
                "reaim_heights": (),
            },
        },
    )
)


def make_expert(task: str, noise: float = 0.0, **overrides: Any) -> Expert:
    """The registered expert of `task`; `noise` adds smooth detours, `overrides` replace config fields.

    Raises:
        ValueError: no expert is registered for `task`, or an unknown grasp choice.
    """
    if task not in EXPERTS:
        raise ValueError(f"no expert for task {task!r}; choose one of: {', '.join(EXPERTS)}")
    choice = overrides.get("grasp_choice", "canonical")
    if choice not in GRASP_CHOICES:
        raise ValueError(f"unknown grasp_choice {choice!r}; choose one of: {', '.join(GRASP_CHOICES)}")
    return EXPERTS[task](replace(TASK_CONFIGS[task], noise=noise, **overrides))
