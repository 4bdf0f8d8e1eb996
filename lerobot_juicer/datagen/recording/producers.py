"""Episode producers: picklable callables `(env, seed, index) -> Episode` that the runner's workers call."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot_juicer.datagen.recording.episode import Episode, Source
from lerobot_juicer.datagen.recording.recorder import record_episode


@dataclass
class ExpertProducer:
    """Runs an expert built by `make_expert(env) ` for each episode; the expert is made once per worker."""

    factory: Any  # picklable callable: env -> Expert
    source: Source = Source.SCRIPTED
    max_steps: int | None = None
    # False: the expert runs to its end (release and retreat) and the episode ends once the success holds;
    # True: at the first success (the part released and at rest), e.g. for a policy as the expert.
    stop_on_success: bool = False
    settle_steps: int = 5
    # Action space written to the dataset: experts command joint targets; `ee` records the tcp pose
    # those targets put the hand at (forward kinematics), for end-effector policies.
    record_action_space: str = "joint"
    _expert: Any = field(default=None, repr=False)

    def __getstate__(self) -> dict:
        # Sent to worker processes: the expert (bound to this process's env) is rebuilt there.
        return {**self.__dict__, "_expert": None}

    def __call__(self, env, seed: int, index: int = 0) -> Episode:
        if self._expert is None:
            self._expert = self.factory(env)
        episode = record_episode(
            env,
            self._expert,
            seed,
            source=self.source,
            max_steps=self.max_steps,
            stop_on_success=self.stop_on_success,
            settle_steps=self.settle_steps,
        )
        if getattr(self._expert, "discarded", False):  # a teleoperator threw this demonstration away
            episode.success = False
            episode.metadata["failure_reason"] = "discarded by the operator"
        if self.record_action_space == "ee":
            joint_targets_to_ee(env, episode)
        return episode


def joint_targets_to_ee(env, episode: Episode) -> None:
    """Replace each frame's joint-target action by the `ee` action (xyz, 6-D rotation, gripper) it means."""
    for frame in episode.frames:
        frame.action = env.ee_action_for_joint_target(frame.action)
