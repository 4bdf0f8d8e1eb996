"""Episode sources: picklable callables `(env, seed, index) -> Episode` that the runner's workers call."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot_juicer.datagen.episode import Episode, Source
from lerobot_juicer.datagen.recorder import HoldPoseExpert, record_episode


@dataclass
class ExpertSource:
    """Runs an expert built by `make_expert(env) ` for each episode; the expert is made once per worker."""

    factory: Any  # picklable callable: env -> Expert
    source: Source = Source.SCRIPTED
    max_steps: int | None = None
    stop_on_success: bool = True
    settle_steps: int = 5
    _expert: Any = field(default=None, repr=False)

    def __call__(self, env, seed: int, index: int = 0) -> Episode:
        if self._expert is None:
            self._expert = self.factory(env)
        return record_episode(
            env,
            self._expert,
            seed,
            source=self.source,
            max_steps=self.max_steps,
            stop_on_success=self.stop_on_success,
            settle_steps=self.settle_steps,
        )


@dataclass(frozen=True)
class HoldPoseFactory:
    """Factory of `HoldPoseExpert`s: the cheapest real source, for tests and writer benchmarks."""

    steps: int = 10
    sleep_s: float = 0.0

    def __call__(self, env) -> HoldPoseExpert:
        return HoldPoseExpert(self.steps, self.sleep_s)
