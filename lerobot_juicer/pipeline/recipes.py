"""The registry of `juicer-pipeline`'s recipes (`--recipe`): which stages run, at which sizes, on which tasks.

A recipe is a list of stages run by the one stage machinery of `loop.py` (state file, resume only on an
identical config, LeRobot children that die with the pipeline), its presets, the `--env.task` names it
takes and the `PipelineConfig` flags it reads. Recipes are imported only when named, so parsing a
command loads no recipe's dependencies. The checks recipes share (a task of the other world, a text
encoder that cannot load) live here too.
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# name -> "module:attribute" of its `Recipe`, in the order `--recipe`'s choices are listed.
RECIPES: dict[str, str] = {
    "juicer": "lerobot_juicer.pipeline.loop:JUICER",
    "scalingup": "lerobot_juicer.pipeline.scalingup:SCALINGUP",
    "multitask": "lerobot_juicer.pipeline.multitask:MULTITASK",
}
DEFAULT_RECIPE = "juicer"


@dataclass(frozen=True)
class Recipe:
    name: str
    # One line for `--help`-like listings and error messages.
    description: str
    # (stage name, stage function of a `Context` returning the stage's result record), in order.
    stages: list[tuple[str, Callable[[Any], dict]]]
    # preset name -> the recipe's sizes dataclass (frozen); `PipelineConfig`'s size flags override its fields.
    presets: dict[str, Any]
    # The `--env.task` used when none is given.
    default_task: str
    # Raises ValueError naming the valid choices for a task this recipe cannot run.
    check_task: Callable[[str, str], None]
    # `PipelineConfig` fields this recipe reads besides the shared ones (env, preset, seed); a size flag
    # or option outside them is refused, and only these enter the resume fingerprint.
    flags: tuple[str, ...]
    # `PipelineEnvConfig` fields this recipe reads besides task and robot (`--env.screw`); others refused.
    env_flags: tuple[str, ...]
    # `output_dir` when none is given.
    default_output_dir: str
    # The command's last log line from the finished state.
    summary: Callable[[dict], str]
    # preset name -> task -> the preset's fields that differ for that task (applied before size flags).
    task_sizes: dict[str, dict[str, dict]] = field(default_factory=dict)


def load_presets(preset_class: type, path: Path) -> dict[str, Any]:
    """preset name -> `preset_class` of its sizes, from a JSON file of them (policy flags as a tuple)."""
    return {
        name: preset_class(**{**sizes, "policy_args": tuple(sizes["policy_args"])})
        for name, sizes in json.loads(path.read_text()).items()
    }


def get_recipe(name: str) -> Recipe:
    if name not in RECIPES:
        raise ValueError(f"unknown recipe {name!r}; choose one of: {', '.join(RECIPES)}")
    module, attribute = RECIPES[name].split(":")
    return getattr(importlib.import_module(module), attribute)


def env_of_world(task: str, robot: str, own: type, other: type, other_hint: str):
    """`own(task=..., robot=...)`: the env config of `task` in this recipe's world. A task of the other
    world (`other` accepts it) raises one line, `--env.task=<task> is <other_hint>`; any other bad name
    raises `own`'s error, which lists the choices."""
    try:
        return own(task=task, robot=robot)
    except ValueError as error:
        try:
            other(task=task, robot=robot)
        except ValueError:
            raise error from None
        raise ValueError(f"--env.task={task} is {other_hint}") from None


def check_text_encoder(name_or_path: str) -> None:
    """Fails, with juicer_dp's one-line message, when the text encoder's tokenizer cannot be loaded: before
    a language recipe's data-making minutes rather than at training."""
    from transformers import AutoTokenizer

    from lerobot_juicer.policies.juicer_dp.language_juicer_dp import (
        TextEncoderUnavailableError,
        text_encoder_error,
    )

    try:
        AutoTokenizer.from_pretrained(name_or_path)
    except (OSError, ValueError) as error:
        message = text_encoder_error(name_or_path, error).replace("--policy.text_encoder", "--text_encoder")
        raise TextEncoderUnavailableError(message) from None
