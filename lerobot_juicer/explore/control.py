"""Driving the env with joint targets at its control rate and recording every step as a `Frame`.

The one place exploration touches the simulation: skills hand over joint waypoints (sim units, all
motors, one per control step), the controller turns each into the `joint` action in real units,
records the observation and simulation state before it, and steps. The clock only runs forward:
nothing here resets or restores the simulation. When the env terminates (success or failure) or the
task's time budget is spent, `EpisodeOver` unwinds whatever skill is running.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from lerobot_juicer.datagen.recording.episode import Frame

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv


class EpisodeOver(Exception):  # noqa: N818  (reads as a sentence: `except EpisodeOver`)
    """The env terminated or the time budget is spent; `reason` says which."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class Controller:
    """Steps `env` through joint targets, recording frames, until `deadline` seconds of sim time."""

    def __init__(self, env: JuicerEnv, observation: dict[str, Any], deadline: float):
        self.env = env
        self.obs = observation
        self.info = env.info()
        self.deadline = deadline
        self.frames: list[Frame] = []
        self.terminated = False
        self._real_low, self._real_high = env.robot.real_ranges[:, 0], env.robot.real_ranges[:, 1]

    @property
    def frame_index(self) -> int:
        """Index of the next frame: segments are [start, end) in these."""
        return len(self.frames)

    @property
    def time(self) -> float:
        return float(self.env.data.time)

    def q_now(self) -> np.ndarray:
        """Measured joint positions, sim units, all motors."""
        return self.env.data.qpos[self.env._qadr].copy()

    def command(self) -> np.ndarray:
        """The joint targets in effect, sim units."""
        return self.env.data.ctrl[self.env._act].copy()

    def check_over(self) -> None:
        if self.terminated:
            raise EpisodeOver(
                self.info.get("failure_reason", "success" if self.info["is_success"] else "ended")
            )
        if self.time >= self.deadline - 1e-9:
            raise EpisodeOver(f"time budget of {self.deadline:g} s spent")

    def play(self, targets: np.ndarray) -> None:
        """One control step per row of `targets` (sim units, all motors).

        Raises:
            EpisodeOver: the env terminated or the time is up (before or during the segment).
        """
        targets = np.atleast_2d(np.asarray(targets, float))
        for target in targets:
            self.check_over()
            action = np.clip(self.env.robot.to_real(target), self._real_low, self._real_high)
            self.frames.append(Frame(self.obs, action, self.env.get_state(), self.env.task_description))
            self.obs, _, terminated, _, self.info = self.env.step(action)
            self.terminated = bool(terminated)
        self.check_over()

    def hold(self, seconds: float) -> None:
        """Keep the current targets for `seconds`."""
        steps = int(round(seconds * self.env.options.fps))
        if steps > 0:
            self.play(np.repeat(self.command()[None], steps, axis=0))
