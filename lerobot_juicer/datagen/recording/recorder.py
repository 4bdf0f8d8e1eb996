"""Stepping an expert in an env and recording what a dataset needs, with undo support."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.recording.episode import Episode, Expert, Frame, Source, Undo

if TYPE_CHECKING:
    from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv


def record_episode(
    env: JuicerAssemblyEnv,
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
    `settle_steps` extra frames holding the last target let parts come to rest before success is read.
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
        if isinstance(action, Undo):
            n = min(action.frames, len(frames))
            if n:
                env.set_state(frames[-n].sim_state)
                obs = frames[-n].observation
                del frames[-n:]
            continue
        if action is None:
            if settle_steps and last_action is not None:
                for _ in range(settle_steps):
                    frames.append(Frame(obs, last_action, env.get_state(), env.task_description))
                    obs, _, terminated, _, info = env.step(last_action)
                    if terminated:
                        break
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
