"""How the exploration skills choose among what is feasible (`--sampling`): ScalingUp's random draws, or
a demonstrator's habits.

ScalingUp samples every grasp, drop point, drop height, turn and approach distance at random, which
suits its scale (thousands of episodes). With tens of episodes a policy sees each of those choices only
a few times: `canonical` takes, of what is feasible in the scene, the choice the scripted experts'
demonstrator would take, so that scenes alike give motions alike. Both keep verify & retry and fall
back to the next feasible choice where the preferred one fails. Light to import (flag parsing): the
skills' settings are built on demand.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from lerobot_juicer.explore.context import ExploreConfig


@dataclass(frozen=True)
class Sampling:
    description: str
    settings: Callable[[ExploreConfig], ExploreConfig]  # the defaults -> this style's


def _canonical(base: ExploreConfig) -> ExploreConfig:
    placement = replace(base.placement, central=True, height=(0.02, 0.02), preplace=(0.1, 0.1))
    return replace(base, canonical_grasps=True, pregrasp=(0.15, 0.15), placement=placement)


SAMPLING: dict[str, Sampling] = {
    "diverse": Sampling(
        "ScalingUp's: grasps, drop points, heights, turns and approach distances drawn at random",
        lambda base: base,
    ),
    "canonical": Sampling(
        "a demonstrator's habits: grasps in the scripted experts' order, drop points nearest the middle "
        "of the surface, the object's turn kept, the lowest drop height, fixed approach distances",
        _canonical,
    ),
}
DEFAULT_SAMPLING = "diverse"


def check_sampling(name: str) -> None:
    if name not in SAMPLING:
        choices = "; ".join(f"{k} ({v.description})" for k, v in SAMPLING.items())
        raise ValueError(f"unknown --sampling={name!r}; choose one of: {choices}")


def explore_config(name: str) -> ExploreConfig:
    """The skills' settings of sampling style `name`."""
    from lerobot_juicer.explore.context import ExploreConfig

    check_sampling(name)
    return SAMPLING[name].settings(ExploreConfig())
