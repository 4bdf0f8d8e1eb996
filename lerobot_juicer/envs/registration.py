"""Gym ids generated from the task registry: one table, no hand-written `register()` calls."""

from __future__ import annotations

import gymnasium as gym

GYM_NAMESPACE = "juicer"
ENTRY_POINT = "lerobot_juicer.envs.env:JuicerEnv"


def gym_id(gym_name: str) -> str:
    return f"{GYM_NAMESPACE}/{gym_name}-v0"


def register_gym_envs() -> list[str]:
    from lerobot_juicer.envs.tasks import TASKS

    ids = []
    for name, cls in TASKS.items():
        env_id = gym_id(cls.gym_name)
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=ENTRY_POINT,
                kwargs={"task": name},
                max_episode_steps=int(round(cls.episode_seconds * 30)),
            )
        ids.append(env_id)
    return ids
