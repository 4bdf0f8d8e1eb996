"""Sim teleoperation with JUICER's undo: keyboard, gamepad or a LeRobot leader arm drive the follower.

    from lerobot_juicer.datagen.teleop import ScriptedKeys, TeleopExpert, make_teleop_expert
    expert = make_teleop_expert("scripted", steps=[["w"]] * 30 + ["space", [], "u", "enter"])
    episode = record_episode(env, expert, seed=0, source=Source.TELEOP)   # env: action_space="joint"

`juicer-demos --teleop.type=<kind>` records through a `TeleopSession` (`live.py`): every step paced to
the env's fps, the cameras on a local page or in MuJoCo's viewer (`view.py`, `--teleop.view`), the
device and the view closed however the run ends. `--teleop.type=browser` drives the arm from keys held
on that page, for machines without a desktop keyboard.

Default keys (`DEFAULT_KEYMAP`): w/s ±x, a/d ±y, e/q up/down, arrows pitch (up/down) and roll
(left/right), z/c yaw, space toggles the gripper, u undoes 10 frames, enter ends the episode,
backspace discards it (`expert.discarded`).
"""

from lerobot_juicer.datagen.teleop.commands import (
    DEFAULT_KEYMAP,
    MOTION_AXES,
    GripperCommand,
    KeyDevice,
    TeleopCommand,
    TeleopDevice,
    TeleopEvent,
    describe_keymap,
)
from lerobot_juicer.datagen.teleop.devices import (
    BrowserKeys,
    GamepadDevice,
    LeaderArmDevice,
    LiveKeyboard,
    ScriptedKeys,
    TeleopClosedError,
    TeleopUnavailableError,
)
from lerobot_juicer.datagen.teleop.expert import TeleopExpert, TeleopSettings
from lerobot_juicer.datagen.teleop.live import LiveEnv, Pacer, TeleopSession
from lerobot_juicer.datagen.teleop.registry import TELEOP_DEVICES, TELEOP_KINDS, make_teleop_expert

__all__ = [
    "BrowserKeys",
    "DEFAULT_KEYMAP",
    "MOTION_AXES",
    "TELEOP_KINDS",
    "TELEOP_DEVICES",
    "GamepadDevice",
    "GripperCommand",
    "KeyDevice",
    "LeaderArmDevice",
    "LiveEnv",
    "LiveKeyboard",
    "Pacer",
    "ScriptedKeys",
    "TeleopClosedError",
    "TeleopCommand",
    "TeleopEvent",
    "TeleopExpert",
    "TeleopSession",
    "TeleopSettings",
    "TeleopDevice",
    "TeleopUnavailableError",
    "describe_keymap",
    "make_teleop_expert",
]
