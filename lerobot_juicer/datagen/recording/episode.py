"""What every source of episodes produces and what the shared writer consumes.

Sources (scripted experts, teleop, augmentation, rollout harvesting, LLM exploration) differ in how
they choose actions; everything after that — recording the simulation state with each frame, the
dataset schema, shards, resumption, the Hub — is the runner's and the writer's, written once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv


class Source(StrEnum):
    """Provenance of an episode, stored per frame in the dataset's `source` column."""

    SCRIPTED = "scripted"
    TELEOP = "teleop"
    AUGMENTED = "augmented"
    EXPLORED = "explored"
    ROLLOUT = "rollout"


@dataclass
class Frame:
    """One recorded control step: the observation *before* the action, and the state it was taken in."""

    observation: dict[str, Any]  # the env's observation: agent_pos, pixels{front, wrist}, environment_state
    action: np.ndarray  # in the dataset's action space (joint targets in real units, or ee)
    sim_state: np.ndarray  # env.get_state() before the action: reset here to re-render or branch
    task: str  # language for this frame: the task instruction or a sub-task label
    extras: dict[str, Any] = field(default_factory=dict)  # source-specific per-frame columns


@dataclass
class Episode:
    frames: list[Frame]
    success: bool
    source: Source
    seed: int
    metadata: dict[str, Any] = field(default_factory=dict)  # e.g. source episode, failure reason, attempts

    def __len__(self) -> int:
        return len(self.frames)


class Expert(Protocol):
    """A scripted or interactive controller the runner steps until it says it is done.

    `act` returns the next absolute joint target in the robot's real units (what the `joint` action
    space takes), or None once the episode is complete. Experts raise `PlanningFailed` when they find
    no plan; the runner then retries with a new seed up to a limit and counts the failure.
    """

    def reset(self, env: JuicerEnv, rng: np.random.Generator) -> None: ...

    def act(self, observation: dict[str, Any]) -> np.ndarray | None: ...


class PlanningFailed(RuntimeError):  # noqa: N818  (reads as a sentence: `except PlanningFailed`)
    """An expert could not find a feasible plan for this initial state (e.g. unreachable grasp)."""


@dataclass(frozen=True)
class Undo:
    """Returned by an interactive expert's `act`: step back `frames` frames (JUICER's teleop undo).

    The recorder restores the simulation state stored with the earliest dropped frame and drops the
    frames from the episode, so the demonstration continues as if they never happened.
    """

    frames: int = 10


@dataclass(frozen=True)
class Wait:
    """Returned by an interactive expert's `act` before the operator's first input: nothing happens yet.

    The recorder neither steps the simulation nor records a frame, so an episode starts with the
    first frame that changes something and holds no idle frames from before the operator began.
    """


class EpisodeProducer(Protocol):
    """Makes output episode `index` (0-based) with `seed`; called again with a new seed on a retry."""

    def __call__(self, env, seed: int, index: int) -> Episode: ...
