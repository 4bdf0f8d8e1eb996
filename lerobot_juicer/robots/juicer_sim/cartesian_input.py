"""Actions of LeRobot's `keyboard` and `gamepad` teleoperators as joint targets of the simulated follower.

LeRobot's keyboard teleoperator reports the keys held (`{key: None}`) and its gamepad x/y/z deltas plus a
gripper code; a real follower ignores both (they carry no `<motor>.pos`). The simulated follower reads
them as tcp motions of the sim teleop's key map (w/s ±x, a/d ±y, e/q ±z, arrows pitch/roll, z/c yaw,
space toggles the gripper) and turns them into joint targets with the env's IK, as `juicer-demos` does.
"""

from collections.abc import Mapping
from typing import Any

import numpy as np

from lerobot_juicer.datagen.teleop.commands import (
    DEFAULT_KEYMAP,
    MOTION_AXES,
    MOTION_CONTROLS,
    GripperCommand,
    KeyDevice,
    TeleopCommand,
    key_name,
)
from lerobot_juicer.datagen.teleop.expert import TeleopExpert

GAMEPAD_KEYS = frozenset({"delta_x", "delta_y", "delta_z", "gripper"})
# LeRobot's gamepad gripper codes: 0 close, 1 stay, 2 open.
_GAMEPAD_GRIPPER = (GripperCommand.CLOSE, GripperCommand.STAY, GripperCommand.OPEN)
# Motion keys and the gripper toggle; episode keys (undo, done, discard) belong to LeRobot's scripts here.
KEYMAP = {k: c for k, c in DEFAULT_KEYMAP.items() if c in MOTION_CONTROLS or c == "gripper"}


def is_cartesian(action: Mapping[Any, Any]) -> bool:
    """True for an action without `<motor>.pos` entries (a keyboard's held keys or a gamepad's deltas)."""
    return not any(isinstance(k, str) and k.endswith(".pos") for k in action)


class _Relay(KeyDevice):
    """The teleop device whose input is whatever the last action carried."""

    def __init__(self):
        super().__init__(KEYMAP)
        self.keys: frozenset[str] = frozenset()
        self.command: TeleopCommand | None = None

    def _held(self) -> frozenset[str]:
        return self.keys

    def poll(self) -> TeleopCommand:
        return self.command if self.command is not None else super().poll()


class CartesianInput:
    """Keeps a tcp target that held keys or gamepad deltas move; `joint_target` solves IK for it."""

    def __init__(self):
        self._relay = _Relay()
        self._expert = TeleopExpert(self._relay)
        self._synced = False

    def forget(self) -> None:
        """The arm was moved by other means (joint targets, a new scene): re-read its pose next time."""
        self._synced = False

    def joint_target(self, env, action: Mapping[Any, Any]) -> np.ndarray:
        """Joint targets (real units, motor order) for one keyboard or gamepad action."""
        if not self._synced:
            self._expert.reset(env, np.random.default_rng(0))
            self._synced = True
        if action and set(action) <= GAMEPAD_KEYS and "delta_x" in action:
            motion = np.zeros(len(MOTION_AXES))
            motion[:3] = [float(action.get(f"delta_{a}", 0.0)) for a in "xyz"]
            grip = _GAMEPAD_GRIPPER[int(action.get("gripper", 1))]
            self._relay.command = TeleopCommand(motion=np.clip(motion, -1.0, 1.0), gripper=grip)
        else:
            self._relay.command = None
            self._relay.keys = frozenset(n for n in map(key_name, action) if n is not None)
        return np.asarray(self._expert.act({}), dtype=np.float64)
