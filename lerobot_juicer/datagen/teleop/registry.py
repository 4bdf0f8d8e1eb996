"""Teleop kinds by name, for `juicer-demos --teleop.type=<kind>`: one entry per input device."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from functools import partial
from typing import Any

from lerobot_juicer.datagen.teleop.commands import TeleopDevice
from lerobot_juicer.datagen.teleop.devices import (
    LEROBOT_LEADERS,
    BrowserKeys,
    GamepadDevice,
    LeaderArmDevice,
    LiveKeyboard,
    ScriptedKeys,
)
from lerobot_juicer.datagen.teleop.expert import TeleopExpert, TeleopSettings

# kind → factory of its device; the factory's keyword arguments are that kind's options.
TELEOP_DEVICES: dict[str, Callable[..., TeleopDevice]] = {
    "keyboard": LiveKeyboard,  # keymap=
    "browser": BrowserKeys,  # keymap=; the keys held on the live-view page (needs --teleop.view=web)
    "scripted": ScriptedKeys,  # steps=[...], keymap=
    "gamepad": GamepadDevice,  # hidapi_fallback=
    # port=, keys="keyboard" | KeyDevice | None, teleop= (a ready device), LeRobot config fields (id=…)
    **{kind: partial(LeaderArmDevice.from_lerobot, kind) for kind in LEROBOT_LEADERS},
}
TELEOP_KINDS: tuple[str, ...] = tuple(TELEOP_DEVICES)

_SETTINGS = frozenset(f.name for f in fields(TeleopSettings))


def make_teleop_expert(kind: str, **options: Any) -> TeleopExpert:
    """The `TeleopExpert` for input `kind` (one of `TELEOP_KINDS`).

    Options named like `TeleopSettings` fields (`translation_step`, `undo_frames`…) configure the
    expert; the rest go to the kind's device, so a misspelt option fails there with a TypeError.
    """
    try:
        factory = TELEOP_DEVICES[kind]
    except KeyError:
        raise ValueError(f"unknown teleop kind {kind!r}; choose one of: {', '.join(TELEOP_KINDS)}") from None
    settings = TeleopSettings(**{k: v for k, v in options.items() if k in _SETTINGS})
    device = factory(**{k: v for k, v in options.items() if k not in _SETTINGS})
    return TeleopExpert(device, settings)
