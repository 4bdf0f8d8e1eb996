"""`AssemblySequenceExpert`: a task's assemblies one after another, each by a `PickAndInsertExpert`
planned from the scene as the one before left it.

`reset` plans the first assembly not yet done (an infeasible initial state still raises `PlanningFailed`
before a frame is recorded); each later one is planned when the previous expert is done, with the parts
already assembled as obstacles, and skipped if it is already done (a scene reset to a state midway, as
augmentation and collect-and-infer do). An assembly that is not done when its expert finishes (a leg that
landed on the rim and fell over) is picked up from where it lies and tried again, before any later one,
up to `attempts` times in all. An assembly whose plan fails ends the episode there: the runner records
what was done and the task's check says it is not solved.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.expert import PickAndInsertExpert
from lerobot_juicer.datagen.recording.episode import PlanningFailed

if TYPE_CHECKING:
    from lerobot_juicer.datagen.experts.pick_and_insert.workspace import ExpertConfig
    from lerobot_juicer.envs.env import JuicerEnv

logger = logging.getLogger(__name__)


class AssemblySequenceExpert:
    """Every assembly of the task in its listed order (the `Expert` protocol).

    `parts` maps a child part to the `ExpertConfig` fields that differ for it (a base held by its knob
    after a leg held across its middle); the rest, noise and grasp choice included, is `config`'s.
    """

    def __init__(
        self, config: ExpertConfig, parts: dict[str, dict[str, Any]] | None = None, attempts: int = 2
    ):
        self.config = config
        self.parts = parts or {}
        self.attempts = attempts  # per assembly and episode
        self._experts: list[PickAndInsertExpert] = []  # one per assembly, kept across episodes (their tools)
        self._current = 0
        self._env: JuicerEnv | None = None
        self._rng: np.random.Generator | None = None

    @property
    def planning_time(self) -> float:
        """s spent planning in the last episode, every assembly's expert together."""
        return sum(e.planning_time for e in self._experts)  # reset zeroes every one

    def reset(self, env: JuicerEnv, rng: np.random.Generator) -> None:
        assemblies = env.task_impl.assemblies
        if len(self._experts) != len(assemblies):
            self._experts = [
                PickAndInsertExpert(replace(self.config, assembly=i, **self.parts.get(a.child, {})))
                for i, a in enumerate(assemblies)
            ]
        for expert in self._experts:
            expert.planning_time = 0.0
        self._env, self._rng, self._current = env, rng, -1
        self._tries = [0] * len(assemblies)
        if not self._start_next():
            raise PlanningFailed("every assembly of the task is already done")

    def act(self, observation: dict[str, Any]) -> np.ndarray | None:
        while True:
            action = self._experts[self._current].act(observation)
            if action is not None:
                return action
            try:
                if not self._start_next():
                    return None
            except PlanningFailed as err:
                logger.info(
                    "%s: assembly %d of %d not planned, episode ends: %s",
                    self._env.task,
                    self._current + 1,
                    len(self._experts),
                    err,
                )
                return None

    def _start_next(self) -> bool:
        """Plan the first assembly not done yet with tries left; False when there is none."""
        env = self._env
        done = env.task_impl.assembled(env.model, env.data, env.robot_geoms)
        left = [i for i in range(len(self._experts)) if not done[i] and self._tries[i] < self.attempts]
        if not left:
            return False
        self._current = left[0]
        self._tries[self._current] += 1
        expert = self._experts[self._current]
        spent = expert.planning_time  # a retry's reset restarts the count
        expert.reset(env, self._rng)
        expert.planning_time += spent
        return True
