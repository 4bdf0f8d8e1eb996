"""Stepping an expert in an env and recording what a dataset needs, with undo support."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.recording.episode import Episode, Expert, Frame, Source, Undo, Wait

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv


def record_episode(
    env: JuicerEnv,
    expert: Expert,
    seed: int,
    source: Source = Source.SCRIPTED,
    max_steps: int | None = None,
    stop_on_success: bool = False,
    settle_steps: int = 0,
) -> Episode:
    """Reset `env` with `seed`, run `expert` until it is done, and return the recorded episode.

    Each frame holds the observation and the simulation state *before* its action, so resetting to
    `frame.sim_state` and replaying `frame.action` onwards reproduces the episode exactly.

    The expert runs to its end (a scripted plan's release and retreat, an operator's "done") even when
    the env reports success earlier; `stop_on_success` ends the episode at the first success instead.
    Afterwards up to `settle_steps` frames hold the last target, until a recorded frame's state is a
    success (the part released and at rest): an episode that succeeds ends in a successful state.
    An env failure (unstable simulation) ends the episode at once.
    """
    obs, info = env.reset(seed=seed)
    # A generator of its own, so the expert's draws and the env's never shift each other. It is seeded
    # like the layout's (the same numbers): the scripted experts' success rates were tuned on it.
    expert.reset(env, np.random.default_rng(seed))
    frames: list[Frame] = []
    limit = max_steps or 10**9
    last_action = None
    while len(frames) < limit:
        action = expert.act(obs)
        if isinstance(action, Wait):
            continue
        if isinstance(action, Undo):
            n = min(action.frames, len(frames))
            if n:
                env.set_state(frames[-n].sim_state)
                obs = frames[-n].observation
                del frames[-n:]
            continue
        if action is None:
            if last_action is not None:
                obs, info = _settle(env, obs, last_action, frames, min(settle_steps, limit - len(frames)))
            break
        action = np.asarray(action, dtype=np.float64)
        frames.append(Frame(obs, action, env.get_state(), env.task_description))
        obs, _, terminated, _, info = env.step(action)
        last_action = action
        if terminated and (stop_on_success or not info["is_success"]):
            break
    return Episode(
        frames=frames,
        success=bool(info["is_success"]),
        source=source,
        seed=seed,
        metadata={k: v for k, v in info.items() if k in ("failure_reason", "parts_assembled")},
    )


def _settle(
    env: JuicerEnv, obs: dict, action: np.ndarray, frames: list[Frame], steps: int
) -> tuple[dict, dict]:
    """Hold `action` for up to `steps` frames, stopping after the first one recorded in a successful state.

    Returns the last observation and the info that decides the episode: that successful state's, else the
    last step's.
    """
    info = env.info()
    for _ in range(steps):
        before = info
        frames.append(Frame(obs, action, env.get_state(), env.task_description))
        obs, _, _, _, info = env.step(action)
        if before["is_success"]:
            return obs, before
        if "failure_reason" in info:
            break
    return obs, info
