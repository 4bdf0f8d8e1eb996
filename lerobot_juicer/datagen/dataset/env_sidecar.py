"""`meta/juicer_env.json`: the simulation settings a dataset was recorded with, so its `sim_state` can be
reset and re-rendered later."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

ENV_SIDECAR = Path("meta") / "juicer_env.json"


def write_env_config(root: Path, env_kwargs: dict, generator: str) -> None:
    """Record how the simulation was configured, so any episode can be reset and re-rendered later.

    A sidecar in `meta/` that LeRobot ignores: the geometry (clearance), cameras and robot must match
    for `sim_state` to mean the same thing.
    """
    payload = {
        "generator": generator,
        "env": {k: list(v) if isinstance(v, tuple) else v for k, v in env_kwargs.items()},
    }
    (Path(root) / ENV_SIDECAR).write_text(json.dumps(payload, indent=1))


def read_env_config(root: Path) -> dict:
    path = Path(root) / ENV_SIDECAR
    if not path.exists():
        raise FileNotFoundError(
            f"{path} not found: this dataset was not generated in lerobot-juicer's simulation, so its frames "
            "cannot be reset or re-rendered (sim_state needs the same env configuration)"
        )
    try:
        env = json.loads(path.read_text())["env"]
    except (json.JSONDecodeError, KeyError) as e:
        raise ValueError(f"{path} is malformed (expected a JSON object with an 'env' field): {e}") from e
    if "image_size" in env:
        env["image_size"] = tuple(env["image_size"])
    return env


def copy_env_config(src_root: Path, dst_root: Path) -> None:
    src = Path(src_root) / ENV_SIDECAR
    if src.exists():
        (Path(dst_root) / ENV_SIDECAR).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, Path(dst_root) / ENV_SIDECAR)


def env_from_dataset(root: Path, **overrides):
    """The simulation a dataset was recorded in (for resets to its `sim_state`)."""
    from lerobot_juicer.envs.env import JuicerEnv

    return JuicerEnv(**{**read_env_config(root), **overrides})
