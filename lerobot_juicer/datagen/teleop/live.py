"""Teleoperating as a person does it: the simulation paced to the wall clock and shown while it runs.

`TeleopSession` is the `EpisodeProducer` that `juicer-demos --teleop.type=…` records with. It wraps each
worker env in a `LiveEnv`, whose every `step` returns no earlier than its frame's wall-clock time (so a
frame's `timestamp` in the dataset is when the operator saw it) and hands the new observation to the
views (`view.py`). The session owns the teleop expert's device and the views and closes them together
on every way out: the end of the run, an exception, Ctrl+C.

    with TeleopSession(make_teleop_expert("keyboard"), view="web") as session:
        generate(cfg, ..., producer=session)
"""

from __future__ import annotations

import contextlib
import logging
import time
from typing import Any

from lerobot.utils.robot_utils import precise_sleep

from lerobot_juicer.datagen.recording.episode import Episode, Source
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.datagen.teleop.view import View, WebView, make_view

logger = logging.getLogger(__name__)


class Pacer:
    """Holds a control loop to the wall clock: the k-th `wait` after `restart` returns at start + k/fps.

    Deadlines are absolute, so a step that runs long is made up by the steps after it and the average
    rate stays `fps`. A loop more than `max_lag` seconds behind starts a new schedule from now instead
    of racing through the missed frames (the operator would see the arm lurch).
    """

    def __init__(self, fps: float, max_lag: float = 0.25):
        if fps <= 0:
            raise ValueError(f"pacing needs a positive fps, got {fps}")
        self.fps, self.max_lag = float(fps), max_lag
        self.restarts = 0  # schedules abandoned because the loop fell `max_lag` behind
        self.restart()

    def restart(self) -> None:
        self._start, self._ticks = time.perf_counter(), 0

    def wait(self) -> None:
        self._ticks += 1
        deadline = self._start + self._ticks / self.fps
        behind = time.perf_counter() - deadline
        if behind > self.max_lag:
            self.restarts += 1
            logger.warning(
                "teleop: %.0f ms behind real time (the simulation is slower than %g fps here); "
                "pacing restarts from now",
                1000 * behind,
                self.fps,
            )
            self.restart()
            return
        precise_sleep(deadline - time.perf_counter())


class LiveEnv:
    """An env as an operator drives it: each step paced to the wall clock and shown on the views.

    Only `reset`, `step` and `set_state` (the recorder's undo) are intercepted; every other attribute is
    the wrapped env's, so the recorder and the teleop expert use it as they would the env itself.
    """

    def __init__(self, env, views: list[View], realtime: bool = True):
        self.env, self.views = env, views
        self.pacer = Pacer(env.metadata["render_fps"]) if realtime else None
        self.episode: int | None = None  # the output episode being recorded, for the views' caption
        # After a reset or an undo the schedule starts at the next step: the first frame is when the
        # operator's first command is applied, however long the reset and the device's set-up took.
        self._new_schedule = True

    def __getattr__(self, name: str) -> Any:  # only reached for names LiveEnv does not define
        return getattr(self.env, name)

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self._show(observation)
        self._new_schedule = True
        return observation, info

    def step(self, action):
        if self.pacer is not None and self._new_schedule:
            self.pacer.restart()
            self._new_schedule = False
        result = self.env.step(action)
        if self.pacer is not None:
            self.pacer.wait()  # before showing: the picture appears when its frame is due
        self._show(result[0])
        return result

    def set_state(self, state) -> None:
        self.env.set_state(state)
        self._show(None)  # an undo: the views jump back with the simulation
        self._new_schedule = True

    def _show(self, observation: dict | None) -> None:
        for view in self.views:
            view.show(self.env, observation, episode=self.episode)


class TeleopSession:
    """Records teleop episodes live: an `EpisodeProducer` that owns the expert's device and the views.

    Args:
        expert: a `TeleopExpert` (see `make_teleop_expert`); its device is closed with the session.
        view: "web" (a page on `host:port` showing the cameras), "mujoco" (MuJoCo's viewer, needs a
            display), "none", or "auto" (mujoco when a display exists, else web).
        realtime: pace every step to the env's fps (False: as fast as the simulation runs).
        producer_options: `ExpertProducer` fields (max_steps, record_action_space…).
    """

    def __init__(
        self,
        expert,
        view: str = "auto",
        host: str = "127.0.0.1",
        port: int = 8766,
        realtime: bool = True,
        **producer_options: Any,
    ):
        self.expert, self.realtime = expert, realtime
        self.producer = ExpertProducer(self._the_expert, source=Source.TELEOP, **producer_options)
        self.live: LiveEnv | None = None  # around the env of the latest episode
        try:
            self.views = [v for v in [make_view(view, device=expert.device, host=host, port=port)] if v]
        except BaseException:
            expert.close()
            raise

    def _the_expert(self, env):
        """The producer's factory: one expert (one device) for the whole session."""
        return self.expert

    @property
    def urls(self) -> list[str]:
        """Where the web views can be opened."""
        return [view.url for view in self.views if isinstance(view, WebView)]

    def __call__(self, env, seed: int, index: int = 0) -> Episode:
        if self.live is None or self.live.env is not env:
            self.live = LiveEnv(env, self.views, self.realtime)
        self.live.episode = index
        return self.producer(self.live, seed, index)

    def close(self) -> None:
        """Close the views and the device; each is closed even when another fails to."""
        with contextlib.ExitStack() as stack:
            stack.callback(self.expert.close)
            for view in self.views:
                stack.callback(view.close)

    def __enter__(self) -> TeleopSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
