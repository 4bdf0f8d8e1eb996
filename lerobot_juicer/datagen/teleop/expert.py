"""`TeleopExpert`: an operator's input device as an `Expert`, with JUICER's undo.

Cartesian devices (keyboard, gamepad) move a tcp *target* that the expert keeps and turns into joint
targets with the env's IK every step; integrating onto a kept target rather than onto the measured
pose keeps a held key from drifting as the arm lags. Leader arms give joint targets directly. Either
way `act` returns joint targets in the follower's real units, so teleop episodes share the schema of
every other device.

Undo has two halves: the recorder restores the simulation state and drops the frames, and the expert
restores its own target from before the dropped frames, so the demonstration resumes exactly where it
stood (the same keys after an undo produce the same actions, bit for bit).

Recording starts at the operator's first input: until a command would change the target (a key or
stick moved, the gripper toggled, a leader arm more than `start_deadband` away from the target), `act`
waits one control period and returns `Wait`, and the recorder records nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lerobot_juicer.datagen.recording.episode import Undo, Wait
from lerobot_juicer.datagen.teleop.commands import GripperCommand, TeleopCommand, TeleopDevice, TeleopEvent
from lerobot_juicer.datagen.teleop.devices import joint_target
from lerobot_juicer.transforms import rot6d_to_matrix, rotation_angle, rotation_from_vector

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv


@dataclass(frozen=True)
class TeleopSettings:
    """How far one step of full input moves the target, and the limits that keep it sane."""

    translation_step: float = 0.004  # m per step: 12 cm/s at 30 fps, slow enough to place a peg
    rotation_step: float = 0.04  # rad per step: about 70 °/s at 30 fps
    gripper_open: float = 60.0  # gripper target (0–100) that "open" and the toggle use
    gripper_closed: float = 0.0
    undo_frames: int = 10  # JUICER steps back 10 frames per undo press
    min_height: float = 0.01  # m: the tcp target stays this far above the table top
    # Anti-windup: when IK misses the target by more than this (unreachable, joint limit, 5-DoF wrist),
    # the target snaps to what was reached, so backing out of a limit responds at once.
    position_windup: float = 0.01  # m
    rotation_windup: float = 0.15  # rad
    # Leader arms: largest joint-target change per step in real units (None: follow exactly). Limits
    # the jump after an undo, when the leader is still where the operator left it.
    max_joint_step: float | None = None
    # Frames before the operator's first input are not recorded (False: record from the reset on).
    start_on_input: bool = True
    # Real units (degrees, gripper 0–100): a leader arm closer than this to the target is not input yet.
    start_deadband: float = 2.0


@dataclass(frozen=True)
class _Target:
    """What the expert commands; one is kept per recorded frame so that undo can restore it."""

    joints: np.ndarray  # real units, motor order: the action
    position: np.ndarray  # tcp target, base frame
    rotation: np.ndarray  # tcp target orientation, 3×3
    gripper: float  # 0–100


_GRIPPER_RULES: dict[GripperCommand, Callable[[float, TeleopSettings], float]] = {
    GripperCommand.STAY: lambda g, s: g,
    GripperCommand.OPEN: lambda g, s: s.gripper_open,
    GripperCommand.CLOSE: lambda g, s: s.gripper_closed,
    # Anything past halfway counts as open, so the first toggle from the half-open home pose opens.
    GripperCommand.TOGGLE: lambda g, s: (
        s.gripper_closed if g > (s.gripper_open + s.gripper_closed) / 2 else s.gripper_open
    ),
}


class TeleopExpert:
    """An `Expert` driven by a `TeleopDevice`; returns `Wait` before the first input, `Undo` on undo and
    None on done or discard.

    After an episode ends, `discarded` says whether the operator threw it away: the caller should not
    write such an episode. Call `close()` (or use it as a context manager) to release the device.
    """

    def __init__(self, device: TeleopDevice, settings: TeleopSettings | None = None):
        self.device = device
        self.settings = settings or TeleopSettings()
        self.discarded = False
        self._env: JuicerEnv | None = None
        self._target: _Target | None = None
        self._history: list[_Target] = []  # the target before each emitted action
        self._waiting = False  # no input from the operator yet this episode

    def reset(self, env: JuicerEnv, rng: np.random.Generator) -> None:
        if env.action_mode != "joint":
            raise ValueError(
                f"TeleopExpert returns joint targets; make the env with action_space='joint' "
                f"(got {env.action_mode!r})"
            )
        self.device.check(env)
        self.device.connect()
        self.device.start_episode()
        self._env, self.discarded, self._history = env, False, []
        self._waiting = self.settings.start_on_input
        pose = env.ee_pose()
        joints = env.joint_positions()
        joints[-1] = pose[9]  # the gripper's commanded target, not where the jaw happens to be
        self._target = _Target(joints, pose[:3].copy(), rot6d_to_matrix(pose[3:9]), float(pose[9]))

    def act(self, observation: dict[str, Any]) -> np.ndarray | Undo | Wait | None:
        command = self.device.poll()
        for event, handler in self._EVENT_HANDLERS.items():  # in priority order: discard wins
            if event in command.events:
                return handler(self)
        target = self._follow(command.joints) if command.joints is not None else self._move(command)
        if self._waiting:
            if not self._is_input(command, target):
                time.sleep(1.0 / self._env.metadata["render_fps"])  # the device's next reading is due
                return Wait()
            self._waiting = False
        self._history.append(self._target)
        self._target = target
        return self._target.joints.copy()

    def _is_input(self, command: TeleopCommand, target: _Target) -> bool:
        """Whether the operator did something: moved a key or stick, changed the gripper, or holds a
        leader arm away from where the follower is commanded to be."""
        if command.joints is not None:  # the reading itself: a rate limit may hold the target back
            reading = np.asarray(joint_target(command.joints, self._env.robot.feature_names), np.float64)
            return np.abs(reading - self._target.joints).max() > self.settings.start_deadband
        return target.gripper != self._target.gripper or bool(np.any(command.motion != 0))

    @property
    def tcp_target(self) -> np.ndarray:
        """The tcp position the expert is steering to (base frame), after workspace clamping."""
        return self._target.position.copy()

    def close(self) -> None:
        self.device.disconnect()

    def __enter__(self) -> TeleopExpert:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ events
    def _discard(self) -> None:
        self.discarded = True
        return None

    def _done(self) -> None:
        return None

    def _undo(self) -> Undo:
        n = min(self.settings.undo_frames, len(self._history))
        if n:
            self._target = self._history[-n]
            del self._history[-n:]
        return Undo(n)

    _EVENT_HANDLERS: dict[TeleopEvent, Callable[[TeleopExpert], Any]] = {
        TeleopEvent.DISCARD: _discard,
        TeleopEvent.DONE: _done,
        TeleopEvent.UNDO: _undo,
    }

    # ------------------------------------------------------------------ targets
    def _move(self, command: TeleopCommand) -> _Target:
        """Integrate a Cartesian command onto the target and solve IK for it."""
        s, t, env = self.settings, self._target, self._env
        position = self._clamp(t.position + command.motion[:3] * s.translation_step)
        rotation = t.rotation @ rotation_from_vector(command.motion[3:] * s.rotation_step)
        gripper = _GRIPPER_RULES[command.gripper](t.gripper, s)
        ik = env.ik
        seed = env.robot.to_sim(env.joint_positions())
        q = np.append(ik.solve(seed, position, rotation), seed[-1])
        reached_position, reached_rotation = ik.forward(q)
        if np.linalg.norm(reached_position - position) > s.position_windup:
            position = reached_position
        if rotation_angle(reached_rotation, rotation) > s.rotation_windup:
            rotation = reached_rotation
        joints = env.robot.to_real(q)
        joints[-1] = gripper
        return _Target(self._within_limits(joints), position, rotation, gripper)

    def _follow(self, reading: Mapping[str, float]) -> _Target:
        """A leader arm's reading as the joint target, optionally rate-limited."""
        t, step = self._target, self.settings.max_joint_step
        joints = np.asarray(joint_target(reading, self._env.robot.feature_names), dtype=np.float64)
        if step is not None:
            joints = t.joints + np.clip(joints - t.joints, -step, step)
        joints = self._within_limits(joints)
        return _Target(joints, t.position, t.rotation, float(joints[-1]))

    def _within_limits(self, joints: np.ndarray) -> np.ndarray:
        """Clip to the follower's ranges here, so the recorded action is the one executed."""
        ranges = self._env.robot.real_ranges
        return np.clip(joints, ranges[:, 0], ranges[:, 1])

    def _clamp(self, position: np.ndarray) -> np.ndarray:
        """Keep the tcp target in the arm's workspace: within reach of the shoulder, above the table."""
        robot = self._env.robot
        shoulder = np.asarray(robot.joints[1].anchor, dtype=np.float64)  # where `reach` is measured from
        offset = position - shoulder
        distance = float(np.linalg.norm(offset))
        if distance > robot.reach:
            position = shoulder + offset * (robot.reach / distance)
        return np.array([position[0], position[1], max(position[2], self.settings.min_height)])
