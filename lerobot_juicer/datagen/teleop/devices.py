"""Input devices: scripted keys, LeRobot's keyboard and gamepad teleoperators, LeRobot leader arms.

LeRobot's device classes are used as they are (connect, `get_action`, `get_teleop_events`), wrapped so
that each yields `TeleopCommand`s; their optional dependencies (pynput, pygame, hidapi) are checked
before construction so that a missing one fails with what to use instead, not an ImportError deep in
LeRobot.
"""

from __future__ import annotations

import importlib
import logging
import threading
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from lerobot_juicer.datagen.teleop.commands import (
    GripperCommand,
    KeyDevice,
    TeleopCommand,
    TeleopDevice,
    TeleopEvent,
    describe_keymap,
    key_name,
)
from lerobot_juicer.errors import UserError

logger = logging.getLogger(__name__)

HEADLESS_ALTERNATIVES = (
    "for headless runs replay keys with kind='scripted' (ScriptedKeys), or drive the follower with a "
    "leader arm (so100_leader, so101_leader, koch_leader)"
)


class TeleopUnavailableError(UserError, RuntimeError):
    """The requested input device cannot work here (missing package, no display, nothing plugged in)."""


class TeleopClosedError(UserError, RuntimeError):
    """The operator closed the device mid-episode (LeRobot's keyboard stops listening on Esc)."""


class ScriptedKeys(KeyDevice):
    """Replays the keys held at each step: headless teleop for tests, demos and bug reports.

    Each step is one key name or a collection of key names held together; `[]` holds nothing. A key in
    consecutive steps counts as held, so a press control fires again only after a step without it.
    When the script runs out the episode is done, so a script is a complete demonstration.
    """

    def __init__(self, steps: Iterable[str | Iterable[str]], keymap: Mapping[str, str] | None = None):
        super().__init__(keymap)
        self.steps = [frozenset({s}) if isinstance(s, str) else frozenset(s) for s in steps]
        unknown = sorted(set().union(*self.steps) - set(self.keymap))
        if unknown:
            raise ValueError(f"script uses keys {unknown} that the key map does not bind")
        self._next = 0

    def start_episode(self) -> None:
        self._next, self._previous = 0, frozenset()

    def _held(self) -> frozenset[str]:
        self._next += 1
        return self.steps[self._next - 1] if self._next <= len(self.steps) else frozenset()

    def poll(self) -> TeleopCommand:
        command = super().poll()
        if self._next <= len(self.steps):
            return command
        return TeleopCommand(command.motion, command.gripper, command.events | {TeleopEvent.DONE})


class LiveKeyboard(KeyDevice):
    """The local keyboard through LeRobot's `KeyboardTeleop` (pynput), whose actions are the held keys.

    Presses shorter than one control step (33 ms at 30 fps) can be missed, as LeRobot reports key state
    rather than key events; ordinary taps last longer.
    """

    def __init__(self, keymap: Mapping[str, str] | None = None, teleop: Any = None):
        super().__init__(keymap)
        if teleop is None:
            teleop = _lerobot_keyboard()
        self.teleop = teleop

    def connect(self) -> None:
        if self.teleop.is_connected:
            return
        self.teleop.connect()
        if not self.teleop.is_connected:
            raise TeleopUnavailableError(f"the keyboard listener did not start; {HEADLESS_ALTERNATIVES}")
        logger.info("teleop keys:\n%s", describe_keymap(self.keymap))

    def disconnect(self) -> None:
        if self.teleop.is_connected:
            self.teleop.disconnect()

    def _held(self) -> set[str]:
        if not self.teleop.is_connected:
            raise TeleopClosedError("the keyboard stopped listening (Esc pressed?)")
        return {n for n in map(key_name, self.teleop.get_action()) if n is not None}


class BrowserKeys(KeyDevice):
    """Keys held on the live-view page (`--teleop.type=browser`): teleop where no desktop keyboard is read.

    The page sends the set of held keys on every key-down and key-up (`update`, from the server's
    thread). A key pressed and released between two control steps counts as held at the next step,
    so a quick tap still moves the arm one step and fires its press control.
    """

    def __init__(self, keymap: Mapping[str, str] | None = None):
        super().__init__(keymap)
        self._lock = threading.Lock()
        self._down: frozenset[str] = frozenset()  # held on the page now
        self._tapped: set[str] = set()  # went down since the last step
        self._closed = False  # the session ended: an episode still waiting for keys must end too

    def connect(self) -> None:
        self._closed = False

    def update(self, held: Iterable[str]) -> None:
        keys = frozenset(held)
        with self._lock:
            self._tapped |= keys - self._down
            self._down = keys

    def disconnect(self) -> None:
        with self._lock:
            self._down, self._tapped, self._closed = frozenset(), set(), True

    def _held(self) -> frozenset[str]:
        with self._lock:
            if self._closed:
                raise TeleopClosedError("the live page's teleop session was closed")
            keys, self._tapped = self._down | self._tapped, set()
        return keys


def _lerobot_keyboard():
    from lerobot.utils.import_utils import _pynput_available
    from lerobot.utils.keyboard_input import pynput_can_capture

    if not pynput_can_capture():
        reason = (
            "it needs a desktop session (X11, Windows or macOS) and none is available"
            if _pynput_available
            else "pynput is not installed (pip install 'lerobot[pynput-dep]') and it needs a desktop session"
        )
        raise TeleopUnavailableError(
            f"live keyboard teleop is unavailable: {reason}; {HEADLESS_ALTERNATIVES}"
        )
    from lerobot.teleoperators.keyboard import KeyboardTeleop, KeyboardTeleopConfig

    return KeyboardTeleop(KeyboardTeleopConfig())


# LeRobot's gamepad reports the gripper as 0 close / 1 stay / 2 open (`GripperAction`).
_GAMEPAD_GRIPPER = (GripperCommand.CLOSE, GripperCommand.STAY, GripperCommand.OPEN)


class GamepadDevice(TeleopDevice):
    """A gamepad through LeRobot's `GamepadTeleop`: translation from the sticks, gripper, episode keys.

    LeRobot's gamepad exposes x/y/z deltas and no rotation, so wrist pitch/roll stay where they are;
    its episode buttons are read as Y/Triangle (success) = done, X/Square (re-record) = undo and
    A/Cross (failure) = discard.
    """

    def __init__(self, hidapi_fallback: bool = False, teleop: Any = None):
        if teleop is None:
            teleop = _lerobot_gamepad(hidapi_fallback)
        self.teleop = teleop

    def connect(self) -> None:
        if not self.teleop.is_connected:
            self.teleop.connect()
        if not getattr(self.teleop.gamepad, "running", True):
            self.teleop.disconnect()
            raise TeleopUnavailableError(f"no gamepad found; {HEADLESS_ALTERNATIVES}")

    def disconnect(self) -> None:
        if self.teleop.is_connected:
            self.teleop.disconnect()

    def poll(self) -> TeleopCommand:
        from lerobot.teleoperators.utils import TeleopEvents

        action = self.teleop.get_action()
        flags = self.teleop.get_teleop_events()
        events = {TeleopEvent.DONE} if flags.get(TeleopEvents.SUCCESS) else set()
        if flags.get(TeleopEvents.RERECORD_EPISODE):
            events.add(TeleopEvent.UNDO)
        elif flags.get(TeleopEvents.TERMINATE_EPISODE):
            events.add(TeleopEvent.DISCARD)
        motion = [float(action[f"delta_{a}"]) for a in "xyz"] + [0.0, 0.0, 0.0]
        return TeleopCommand(
            motion=np.clip(motion, -1.0, 1.0),
            gripper=_GAMEPAD_GRIPPER[int(action.get("gripper", 1))],
            events=frozenset(events),
        )


def _lerobot_gamepad(hidapi_fallback: bool):
    from lerobot.utils.import_utils import _hidapi_available, _pygame_available

    package, available = ("hidapi", _hidapi_available) if hidapi_fallback else ("pygame", _pygame_available)
    if not available:
        raise TeleopUnavailableError(
            f"gamepad teleop needs {package} (pip install 'lerobot[gamepad]'); {HEADLESS_ALTERNATIVES}"
        )
    from lerobot.teleoperators.gamepad import GamepadTeleop, GamepadTeleopConfig

    return GamepadTeleop(GamepadTeleopConfig(use_gripper=True, hidapi_fallback=hidapi_fallback))


# LeRobot leader arms this plugin's followers match: teleoperator type → the LeRobot module registering it.
LEROBOT_LEADERS: dict[str, str] = {
    "so100_leader": "lerobot.teleoperators.so_leader",
    "so101_leader": "lerobot.teleoperators.so_leader",
    "koch_leader": "lerobot.teleoperators.koch_leader",
}


class LeaderArmDevice(TeleopDevice):
    """A LeRobot leader arm: its `get_action()` (`<motor>.pos` in follower units) is the joint target.

    A leader arm has no buttons, so undo / done / discard come from `keys` (any `KeyDevice`: the live
    keyboard or a script); only their press controls are used. Without keys an episode ends at the
    recorder's step limit.
    """

    def __init__(self, teleop: Any, keys: KeyDevice | None = None, units: str | None = None):
        self.teleop, self.keys = teleop, keys
        self.units = units  # the follower units the leader reports; None when unknown (e.g. a fake)

    @classmethod
    def from_lerobot(
        cls,
        kind: str,
        port: str | None = None,
        teleop: Any = None,
        keys: KeyDevice | str | None = "keyboard",
        **config: Any,
    ) -> LeaderArmDevice:
        """Build LeRobot's teleoperator `kind` on `port` (or wrap a ready `teleop`), plus its event keys.

        `config` goes to LeRobot's config class (`id`, `calibration_dir`, `use_degrees`…); `keys` is a
        `KeyDevice`, "keyboard" for the live keyboard, or None.
        """
        units = None
        if teleop is None:
            if port is None:
                raise ValueError(f"{kind} needs port=<the leader arm's serial port>, e.g. /dev/ttyACM0")
            from lerobot.teleoperators import TeleoperatorConfig, make_teleoperator_from_config

            importlib.import_module(LEROBOT_LEADERS[kind])  # registers the config class under `kind`
            lerobot_config = TeleoperatorConfig.get_choice_class(kind)(port=port, **config)
            teleop = make_teleoperator_from_config(lerobot_config)
            # LeRobot's leaders report body joints in degrees only with `use_degrees` (SO arms' default);
            # otherwise in -100..100 of the calibrated range (Koch). Gripper: 0–100 either way.
            units = "degrees" if getattr(lerobot_config, "use_degrees", False) else "range_m100_100"
        if keys is None:
            logger.warning("%s without event keys: no undo/done; episodes end at the step limit", kind)
        return cls(teleop, LiveKeyboard() if keys == "keyboard" else keys, units)

    def connect(self) -> None:
        if not self.teleop.is_connected:
            self.teleop.connect()
        if self.keys is not None:
            self.keys.connect()

    def disconnect(self) -> None:
        if self.teleop.is_connected:
            self.teleop.disconnect()
        if self.keys is not None:
            self.keys.disconnect()

    def start_episode(self) -> None:
        if self.keys is not None:
            self.keys.start_episode()

    def check(self, env) -> None:
        if self.units is not None and self.units != env.robot.units:
            raise ValueError(
                f"this leader arm reports joints in {self.units} but the simulated {env.robot.name} "
                f"follower takes {env.robot.units}; use the matching leader (or use_degrees setting)"
            )

    def poll(self) -> TeleopCommand:
        events = self.keys.poll().events if self.keys is not None else frozenset()
        return TeleopCommand(joints=dict(self.teleop.get_action()), events=events)


def joint_target(reading: Mapping[str, float], feature_names: Sequence[str]) -> list[float]:
    """A leader arm's reading in the follower's motor order, failing clearly on a mismatched arm."""
    missing = [n for n in feature_names if n not in reading]
    if missing:
        raise ValueError(f"leader arm reading lacks {missing}; it reports {sorted(reading)}")
    return [float(reading[n]) for n in feature_names]
