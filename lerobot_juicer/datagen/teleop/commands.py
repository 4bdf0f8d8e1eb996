"""What every teleop input device reports per control step, and the keyboard's key map as data.

Input devices differ wildly (held keys, analogue sticks, a leader arm's encoders), so each device
reduces its device to one `TeleopCommand` per step and the expert only ever sees that. Keyboards share
one translation from "keys held this step" to a command, `KeyDevice`, so the live keyboard and the
scripted replay used by tests behave identically.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class TeleopEvent(StrEnum):
    """Episode-level requests from the operator, fired once per key press."""

    UNDO = "undo"  # step back `TeleopSettings.undo_frames` frames (JUICER's undo)
    DONE = "done"  # the demonstration is finished: end and keep the episode
    DISCARD = "discard"  # end the episode and mark it for the bin


class GripperCommand(StrEnum):
    STAY = "stay"
    TOGGLE = "toggle"  # open if closed, close if open (one key for both)
    OPEN = "open"
    CLOSE = "close"


# Order of the six motion axes in `TeleopCommand.motion`: tcp translation in the robot's base frame
# (x away from the robot, y to its left, z up), then rotation about the tcp's own axes (pitch about the
# jaws' closing axis, yaw about the axis across the palm, roll about the approach axis). Rotation is in
# the tool frame so that "pitch down" means the same thing whichever way the gripper points.
MOTION_AXES = ("x", "y", "z", "pitch", "yaw", "roll")


@dataclass(frozen=True)
class TeleopCommand:
    """One control step of operator input.

    `motion` holds per-axis deflections in [-1, 1] (order `MOTION_AXES`); the expert scales them by its
    step sizes, so devices never need to know the control rate. `joints`, when set, is a leader arm's
    reading (`<motor>.pos` → real units) and replaces the Cartesian fields.
    """

    motion: np.ndarray = field(default_factory=lambda: np.zeros(len(MOTION_AXES)))
    gripper: GripperCommand = GripperCommand.STAY
    events: frozenset[TeleopEvent] = frozenset()
    joints: Mapping[str, float] | None = None


# Key map: key name → control. Key names are pynput's (`"w"`, `"space"`, `"up"`, `"enter"`…, letters
# lower-cased); controls are "+<axis>" / "-<axis>" for motion while held, or a press control ("gripper",
# "open", "close", "undo", "done", "discard") that fires once when the key goes down.
DEFAULT_KEYMAP: dict[str, str] = {
    "w": "+x",  # forward, away from the robot
    "s": "-x",
    "a": "+y",  # left, seen from behind the robot
    "d": "-y",
    "e": "+z",  # up
    "q": "-z",
    "up": "-pitch",  # tip the fingers up
    "down": "+pitch",
    "left": "-roll",
    "right": "+roll",
    "z": "+yaw",
    "c": "-yaw",
    "space": "gripper",  # toggle open / closed
    "u": "undo",
    "enter": "done",
    "backspace": "discard",
}

PRESS_CONTROLS: dict[str, TeleopEvent | GripperCommand] = {
    "gripper": GripperCommand.TOGGLE,
    "open": GripperCommand.OPEN,
    "close": GripperCommand.CLOSE,
    "undo": TeleopEvent.UNDO,
    "done": TeleopEvent.DONE,
    "discard": TeleopEvent.DISCARD,
}
MOTION_CONTROLS: dict[str, np.ndarray] = {
    f"{sign}{axis}": np.eye(len(MOTION_AXES))[i] * (1.0 if sign == "+" else -1.0)
    for i, axis in enumerate(MOTION_AXES)
    for sign in "+-"
}


def describe_keymap(keymap: Mapping[str, str] | None = None) -> str:
    """The key map as operator help, one control per line (what a CLI prints before recording)."""
    by_control: dict[str, list[str]] = {}
    for key, control in (DEFAULT_KEYMAP if keymap is None else keymap).items():
        by_control.setdefault(control, []).append(key)
    return "\n".join(f"{control:>8}: {', '.join(keys)}" for control, keys in by_control.items())


def key_name(key: object) -> str | None:
    """pynput's key objects (and plain strings) as the lower-case names the key map uses.

    pynput reports printable keys as `KeyCode` (LeRobot's `KeyboardTeleop` already unwraps them to
    their `char`, which is None for some dead keys) and the others as `Key` members with a `name`.
    """
    if key is None:
        return None
    name = getattr(key, "name", None) or getattr(key, "char", None) or key
    if not isinstance(name, str):
        return None
    return "space" if name == " " else name.lower()


class TeleopDevice:
    """An input device as the expert sees it: one `poll` per control step, plus lifecycle hooks.

    The hooks default to doing nothing so that simple devices (scripts, fakes) only write `poll`.
    """

    def connect(self) -> None:
        """Open the device; called at every episode start, so it must be a no-op once connected."""

    def disconnect(self) -> None:
        """Release the device (listener threads, serial ports)."""

    def start_episode(self) -> None:
        """A new episode begins (a script rewinds; live devices keep their state)."""

    def check(self, env) -> None:
        """Raise ValueError when this device cannot drive `env` (e.g. a leader arm in other units)."""

    def poll(self) -> TeleopCommand:
        raise NotImplementedError


class KeyDevice(TeleopDevice):
    """Turns the set of keys held at each step into a `TeleopCommand` through a key map.

    Motion keys act while held; press controls fire on the step a key goes down, so holding `u` undoes
    once, not every step. Subclasses only report which keys are held (`_held`).
    """

    def __init__(self, keymap: Mapping[str, str] | None = None):
        self.keymap = dict(DEFAULT_KEYMAP if keymap is None else keymap)
        unknown = sorted({c for c in self.keymap.values() if c not in MOTION_CONTROLS | PRESS_CONTROLS})
        if unknown:
            raise ValueError(
                f"unknown key-map controls {unknown}; choose from: "
                f"{', '.join([*MOTION_CONTROLS, *PRESS_CONTROLS])}"
            )
        self._previous: frozenset[str] = frozenset()

    def _held(self) -> Iterable[str]:
        raise NotImplementedError

    def poll(self) -> TeleopCommand:
        held = frozenset(self._held())
        pressed, self._previous = sorted(held - self._previous), held
        controls = [self.keymap[k] for k in sorted(held) if k in self.keymap]
        motion = sum(
            (MOTION_CONTROLS[c] for c in controls if c in MOTION_CONTROLS), np.zeros(len(MOTION_AXES))
        )
        presses = [PRESS_CONTROLS[self.keymap[k]] for k in pressed if self.keymap.get(k) in PRESS_CONTROLS]
        grippers = [p for p in presses if isinstance(p, GripperCommand)]
        return TeleopCommand(
            motion=np.clip(motion, -1.0, 1.0),
            gripper=grippers[-1] if grippers else GripperCommand.STAY,
            events=frozenset(p for p in presses if isinstance(p, TeleopEvent)),
        )
