"""`JuicerEnv`: the one gymnasium env of both worlds, speaking LeRobot's env contract and real-robot units.

The env owns the robot, the scene, the cameras, exact state, rendering and domain randomization; the
task (`envs/tasks/`: assembly tasks and the tabletop domains) lists its objects and judges the state.
Observation `pixels: {front, wrist}` (uint8 HWC), `agent_pos` (joint positions in the follower's units),
optionally `environment_state` (object poses and joints). Every step reports `info["is_success"]` and
a reward in [0, 1] from the task's `evaluate` (assembly: every part in place, let go and at rest, so an
episode that terminates on success has released its part). The full simulation state is a flat array
(`get_state` / `set_state`, task variables included) so that augmentation, teleop undo and
verify-and-retry can return to any recorded moment and replay it bit for bit. `state()` is the
ScalingUp-style snapshot (objects, links, joints, contacts) that success checks and LLMs read.
"""

from __future__ import annotations

import logging
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import mujoco
import numpy as np

from lerobot_juicer.envs.naming import ROBOT_PREFIX
from lerobot_juicer.envs.randomization import DomainRandomization, DomainRandomizer
from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.envs.robots import RobotSpec
from lerobot_juicer.envs.scene import CAMERAS, SceneOptions, build_scene
from lerobot_juicer.envs.tasks import Randomness, get_task_class
from lerobot_juicer.envs.tasks.base import PART_PREFIX, Evaluation, body_pose
from lerobot_juicer.seeding import DOMAIN_RANDOMIZATION, purpose_rng

if TYPE_CHECKING:
    from lerobot_juicer.envs.ik import EndEffectorIK, IKConfig
    from lerobot_juicer.envs.state_api import EnvState

logger = logging.getLogger(__name__)

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
# A layout the task finds unusable (`Task.layout_ok`) is drawn again, up to LAYOUT_DRAWS times.
LAYOUT_DRAWS = 50
# The gripper counts as closed (grasping) when its command is within this share of its range from shut.
GRIPPER_CLOSED_SHARE = 0.1


class ActionSpace(StrEnum):
    JOINT = "joint"  # absolute joint targets in real units (LeRobot's `action` for SO-100/Koch)
    EE = "ee"  # tcp xyz (m, base frame) + 6-D rotation + gripper 0–100, through IK


class ObsType(StrEnum):
    PIXELS_AGENT_POS = "pixels_agent_pos"
    STATE = "state"  # agent_pos + environment_state, no rendering: fast state-only experiments
    ALL = "pixels_agent_pos_environment_state"


def _positive_size(size, what: str) -> tuple[int, int]:
    height, width = (int(v) for v in size)
    if height <= 0 or width <= 0:
        raise ValueError(f"{what} must be positive (height, width), got {tuple(size)}")
    return height, width


def _choice(enum: type[StrEnum], value: str, what: str) -> StrEnum:
    try:
        return enum(value)
    except ValueError:
        raise ValueError(
            f"unknown {what} {value!r}; choose one of: {', '.join(e.value for e in enum)}"
        ) from None


class JuicerEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str = "peg_in_hole",
        robot: str = "so100",
        action_space: str = "joint",
        obs_type: str = "pixels_agent_pos",
        image_size: tuple[int, int] = (224, 224),
        visualization_size: tuple[int, int] = (224, 224),
        fps: int = 30,
        randomness: str = "low",
        task_options: dict | None = None,
        shadows: bool = False,
        reflections: bool = False,
        domain_randomization: DomainRandomization | dict | None = None,
        terminate_on_success: bool = True,
        render_mode: str = "rgb_array",
        robot_model: str | None = None,
        instruction: str | None = None,
    ):
        self.robot: RobotSpec = get_robot(robot)
        self.task_impl = get_task_class(task)(**(task_options or {}))
        self.action_mode = _choice(ActionSpace, action_space, "action space")
        self.obs_type = _choice(ObsType, obs_type, "obs_type")
        self.randomness = _choice(Randomness, randomness, "randomness level")
        self.options = SceneOptions(
            image_size=tuple(image_size),
            shadows=shadows,
            reflections=reflections,
            fps=fps,
            robot_model=robot_model,
        )
        self.render_mode = render_mode
        # (height, width) of `render()`: the frames of lerobot-eval's videos, whatever the observations' size.
        self.visualization_size = _positive_size(visualization_size, "visualization_size")
        self.terminate_on_success = terminate_on_success
        self.metadata = {**self.metadata, "render_fps": fps}
        self.task = self.task_impl.name
        # What the env tells a policy its task is (`task_description`); another task's instruction tests
        # whether a policy follows language. Success is always this task's own.
        self.task_description = instruction or self.task_impl.description

        self.mj_spec = build_scene(self.robot, self.task_impl, self.options)
        self.model = self.mj_spec.compile()
        self.task_impl.bind(self.model)
        self.data = mujoco.MjData(self.model)
        if isinstance(domain_randomization, dict):
            domain_randomization = DomainRandomization(**domain_randomization)
        self.randomizer = DomainRandomizer(self.model, domain_randomization or DomainRandomization())
        self._randomization_rng: np.random.Generator | None = None  # its own stream, set at reset

        names = [ROBOT_PREFIX + n for n in self.robot.motor_names]
        self._qadr = np.array([self.model.joint(n).qposadr[0] for n in names])
        self._act = np.array([self.model.actuator(n).id for n in names])
        self._camera_ids = {
            "front": self.model.camera("front").id,
            "wrist": self.model.camera(ROBOT_PREFIX + "wrist").id,
        }
        # One renderer per image size, created on first use in the process that renders.
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        body_names = [self.model.body(int(b)).name for b in self.model.geom_bodyid]
        # Every geom of the arm and its gripper: a part they touch is held (or pushed), not assembled.
        self.robot_geoms = np.array([n.startswith(ROBOT_PREFIX) for n in body_names], dtype=bool)
        # The jaws / fingers: what grasps (the state API's grasped objects).
        self.gripper_geoms = np.array(
            [n.startswith(ROBOT_PREFIX) and n.endswith(("_jaw", "_finger")) for n in body_names], dtype=bool
        )
        self._tcp_site = self.model.site(ROBOT_PREFIX + "tcp").id
        low, high = self.robot.real_ranges[-1]  # the gripper command rises with the opening
        shut = np.zeros(len(self.robot.motor_names))
        shut[-1] = low + GRIPPER_CLOSED_SHARE * (high - low)
        self._gripper_closed_ctrl = float(self.robot.to_sim(shut)[-1])
        self._ik = None
        self._warned_bad_action = False
        self._failure: str | None = None

        n_motors = len(self.robot.motor_names)
        real = self.robot.real_ranges
        if self.action_mode is ActionSpace.JOINT:
            self.action_space = gym.spaces.Box(real[:, 0].astype(np.float32), real[:, 1].astype(np.float32))
        else:
            cx, cy = self.robot.workspace_center
            reach = self.robot.reach
            low = np.array([cx - reach, cy - reach, 0.0] + [-1.0] * 6 + [0.0], np.float32)
            high = np.array([cx + reach, cy + reach, reach] + [1.0] * 6 + [100.0], np.float32)
            self.action_space = gym.spaces.Box(low, high)
        obs: dict[str, gym.Space] = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (n_motors,), np.float64),
        }
        if self.obs_type is not ObsType.STATE:
            h, w = self.options.image_size
            obs["pixels"] = gym.spaces.Dict({c: gym.spaces.Box(0, 255, (h, w, 3), np.uint8) for c in CAMERAS})
        if self.obs_type is not ObsType.PIXELS_AGENT_POS:
            n_env = len(self.task_impl.environment_state_names())
            obs["environment_state"] = gym.spaces.Box(-np.inf, np.inf, (n_env,), np.float64)
        self.observation_space = gym.spaces.Dict(obs)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The layout draws from `np_random`, the randomization from a stream of its own: switching
        # randomization on or off never changes the layout of a seed. Unseeded resets continue both.
        if seed is not None:
            self._randomization_rng = purpose_rng(seed, DOMAIN_RANDOMIZATION)
        elif self._randomization_rng is None:
            self._randomization_rng = self.np_random.spawn(1)[0]  # a child: draws nothing from the layout's
        mujoco.mj_resetData(self.model, self.data)
        self._failure = None
        self.task_impl.reset()
        self.randomizer.apply(self._randomization_rng)
        home = self.robot.to_sim(np.asarray(self.robot.home, float))
        self.data.qpos[self._qadr] = home
        self.data.ctrl[self._act] = home
        self._mirror_gripper()
        self._draw_layout()
        return self._observation(), self._info(self._evaluate())

    def _draw_layout(self) -> None:
        start = self.get_state()
        for _ in range(LAYOUT_DRAWS):
            self.set_state(start)
            for part, (pos, quat) in self.task_impl.initial_poses(
                self.robot, self.np_random, self.randomness
            ).items():
                self._place(part, pos, quat)
            mujoco.mj_forward(self.model, self.data)
            self._settle()
            if self.task_impl.layout_ok(self):
                return
        logger.warning("%s: no usable layout in %d draws; using the last one", self.task, LAYOUT_DRAWS)

    def _settle(self) -> None:
        """Let dropped objects come to rest with the arm holding home; the episode clock starts after."""
        seconds = self.task_impl.settle_seconds
        if seconds <= 0:
            return
        self._simulate(int(round(seconds / self.model.opt.timestep)))
        self.data.time = 0.0
        self._failure = None

    def step(self, action: np.ndarray):
        # Actions are taken at float32, the action space's and the dataset's precision, so a recorded
        # episode replayed from its seed and stored actions retraces the recording bit for bit.
        action = np.asarray(action, dtype=np.float32).astype(np.float64)
        ctrl = self._action_to_ctrl(action)
        self.data.ctrl[self._act] = ctrl
        self._simulate(self.options.n_substeps)
        if self._failure is None:
            self._failure = self.task_impl.failure(self)
        evaluation = self._evaluate()
        info = self._info(evaluation)
        terminated = bool(info["is_success"] and self.terminate_on_success) or self._failure is not None
        return self._observation(), evaluation.reward, terminated, False, info

    def render(self) -> np.ndarray:
        return self.render_camera("front", self.visualization_size)

    def close(self):
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    # ------------------------------------------------------------------ state API
    @property
    def state_size(self) -> int:
        return mujoco.mj_stateSize(self.model, STATE_SPEC) + self.task_impl.extra_state().size

    def get_state(self) -> np.ndarray:
        """The full integration state (time, qpos, qvel, act, warm start, ctrl, mocap…) + task variables."""
        buf = np.empty(mujoco.mj_stateSize(self.model, STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, buf, STATE_SPEC)
        return np.concatenate([buf, self.task_impl.extra_state()])

    def set_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=np.float64)
        n = mujoco.mj_stateSize(self.model, STATE_SPEC)
        if state.shape != (self.state_size,):
            raise ValueError(
                f"state has shape {state.shape}, this env ({self.task}/{self.robot.name}) expects ({self.state_size},)"
            )
        mujoco.mj_setState(self.model, self.data, state[:n], STATE_SPEC)
        self.task_impl.set_extra_state(state[n:])
        self._failure = None
        mujoco.mj_forward(self.model, self.data)

    def render_state(
        self,
        state: np.ndarray,
        cameras: tuple[str, ...] = CAMERAS,
        size: tuple[int, int] | None = None,
    ) -> dict[str, np.ndarray]:
        """Images of a stored state (at `size`, default the observations' size), leaving the running
        simulation untouched."""
        saved = self.get_state()
        try:
            self.set_state(state)
            return {c: self.render_camera(c, size) for c in cameras}
        finally:
            self.set_state(saved)

    # ------------------------------------------------------------------ helpers
    def render_camera(self, camera: str, size: tuple[int, int] | None = None) -> np.ndarray:
        """One camera's RGB image (uint8 HWC) at `size` (height, width), default the observations' size."""
        if camera not in self._camera_ids:
            raise ValueError(f"unknown camera {camera!r}; choose one of: {', '.join(self._camera_ids)}")
        size = self.options.image_size if size is None else _positive_size(size, "image size")
        renderer = self._renderers.get(size)
        if renderer is None:
            renderer = self._renderers[size] = mujoco.Renderer(self.model, *size)
        renderer.update_scene(self.data, self._camera_ids[camera])
        return renderer.render()

    def joint_positions(self) -> np.ndarray:
        """Current joint positions in real units (what `agent_pos` reports)."""
        return self.robot.to_real(self.data.qpos[self._qadr])

    def part_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {p.name: body_pose(self.model, self.data, p.name) for p in self.task_impl.parts}

    def scene_description(self) -> dict[str, Any]:
        """The scene as a tree (objects → parts → joints, with activation states) for language tools."""
        parts = []
        for p in self.task_impl.parts:
            pos, quat = body_pose(self.model, self.data, p.name)
            parts.append(
                {
                    "name": p.name,
                    "kind": p.kind,
                    "movable": p.movable,
                    "position": pos.round(4).tolist(),
                    "quaternion": quat.round(4).tolist(),
                    "joints": list(p.joints),
                }
            )
        return {
            "task": self.task,
            "instruction": self.task_description,
            "robot": {
                "name": self.robot.name,
                "joints": dict(
                    zip(self.robot.feature_names, self.joint_positions().round(2).tolist(), strict=True)
                ),
            },
            "objects": parts,
            **self.task_impl.describe(self),
        }

    def state(self) -> EnvState:
        """The state API's snapshot of this moment: objects → links → joints, contacts, boxes, grasps."""
        from lerobot_juicer.envs.state_api import snapshot

        return snapshot(
            self.model,
            self.data,
            gripper_geoms=self.gripper_geoms,
            robot_geoms=self.robot_geoms,
            ee_site=self._tcp_site,
            gripper_closed=bool(self.data.ctrl[self._act[-1]] <= self._gripper_closed_ctrl),
        )

    def scene_tree(self, **style) -> str:
        """The scene as ScalingUp's indented text tree (objects, their parts), e.g. for an LLM prompt."""
        from lerobot_juicer.envs.state_api import scene_tree

        return scene_tree(self.state(), **style)

    @property
    def failure(self) -> str | None:
        """Why the episode ended early (unstable simulation, an object on the floor), or None."""
        return self._failure

    def _place(self, part: str, pos: np.ndarray, quat: np.ndarray) -> None:
        body = self.model.body(PART_PREFIX + part)
        if body.mocapid[0] >= 0:
            self.data.mocap_pos[body.mocapid[0]] = pos
            self.data.mocap_quat[body.mocapid[0]] = quat
        else:
            adr = self.model.joint(PART_PREFIX + part).qposadr[0]
            self.data.qpos[adr : adr + 3] = pos
            self.data.qpos[adr + 3 : adr + 7] = quat

    def _mirror_gripper(self) -> None:
        mirror = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + "gripper_mirror")
        if mirror >= 0:
            self.data.qpos[self.model.jnt_qposadr[mirror]] = self.data.qpos[self._qadr[-1]]

    def _action_to_ctrl(self, action: np.ndarray) -> np.ndarray:
        """Sanitise (NaN → hold, out of range → clip, warn once) and convert to actuator targets."""
        expected = self.action_space.shape
        if action.shape != expected:
            raise ValueError(
                f"action has shape {action.shape}, expected {expected} for action_space={self.action_mode}"
            )
        bad = ~np.isfinite(action)
        low, high = self.action_space.low.astype(np.float64), self.action_space.high.astype(np.float64)
        out_of_range = (action < low) | (action > high)
        if (bad.any() or out_of_range.any()) and not self._warned_bad_action:
            logger.warning(
                "action %s has non-finite or out-of-range values; clipping to the actuator ranges "
                "(further warnings suppressed)",
                np.round(action, 3).tolist(),
            )
            self._warned_bad_action = True
        if self.action_mode is ActionSpace.JOINT:
            held = self.robot.to_real(self.data.ctrl[self._act])
            action = np.clip(np.where(bad, held, action), low, high)
            return self.robot.to_sim(action)
        current = self._ee_command()
        action = np.clip(np.where(bad, current, action), low, high)
        from lerobot_juicer.transforms import rot6d_to_matrix

        return self.robot.to_sim(
            self.joint_target_for_pose(action[:3], rot6d_to_matrix(action[3:9]), action[9])
        )

    def _ee_command(self) -> np.ndarray:
        from lerobot_juicer.transforms import matrix_to_rot6d

        site = self.data.site(ROBOT_PREFIX + "tcp")
        gripper = self.robot.to_real(self.data.ctrl[self._act])[-1]
        return np.concatenate([site.xpos, matrix_to_rot6d(site.xmat.reshape(3, 3)), [gripper]])

    def ee_pose(self) -> np.ndarray:
        """The current tcp pose as an `ee` action (xyz, 6-D rotation, gripper target)."""
        return self._ee_command()

    @property
    def ik(self) -> EndEffectorIK:
        """The IK of `ee` actions and teleop, on a robot-only copy of the simulated arm (built on first use)."""
        if self._ik is None:
            self._ik = self.make_ik()
        return self._ik

    def make_ik(self, config: IKConfig | None = None) -> EndEffectorIK:
        """A new IK solver on the arm this env simulates (the built-in one or `robot_model`), e.g. with a
        planner's iteration count and tolerances."""
        from lerobot_juicer.envs.ik import EndEffectorIK, IKConfig

        return EndEffectorIK(self.robot, self.options.robot_model, config or IKConfig())

    def joint_target_for_pose(
        self, position: np.ndarray, rotation: np.ndarray, gripper: float, start: np.ndarray | None = None
    ) -> np.ndarray:
        """Joint targets in real units that put the tcp at a pose (base frame), solved from the current
        configuration (or from `start`, joint values in real units); `gripper` is the 0–100 command. Every
        end-effector controller goes through here."""
        q_from = self.data.qpos[self._qadr] if start is None else self.robot.to_sim(start)
        q_arm = self.ik.solve(q_from, position, rotation)
        target = self.robot.to_real(np.concatenate([q_arm, [0.0]]))
        target[-1] = gripper
        return target

    def ee_action_for_joint_target(self, target: np.ndarray) -> np.ndarray:
        """The `ee` action (xyz, 6-D rotation, gripper) meaning the same as a joint target in real units."""
        from lerobot_juicer.transforms import matrix_to_rot6d

        position, rotation = self.ik.forward(self.robot.to_sim(target))
        return np.concatenate([position, matrix_to_rot6d(rotation), np.asarray(target)[-1:]])

    def _simulate(self, n_steps: int) -> None:
        """Step the physics; an unstable simulation ends the episode instead of raising.

        MuJoCo resets the data itself when positions, velocities or accelerations go bad and only
        counts a warning, so the counters are what tells us.
        """
        before = self._instability_count()
        if self.task_impl.has_dynamics:
            for _ in range(n_steps):
                mujoco.mj_step(self.model, self.data)
                self.task_impl.after_substep(self)
        else:
            mujoco.mj_step(self.model, self.data, n_steps)
        if self._instability_count() != before or not np.isfinite(self.data.qacc).all():
            self._failure = (
                f"simulation unstable by t={self.data.time:.3f}s (bad positions/velocities/accelerations)"
            )
            logger.warning("%s: %s; ending the episode", self.task, self._failure)

    def _instability_count(self) -> int:
        w = mujoco.mjtWarning
        return sum(
            self.data.warning[k].number for k in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC)
        )

    def _observation(self) -> dict[str, Any]:
        obs: dict[str, Any] = {"agent_pos": self.joint_positions()}
        if self.obs_type is not ObsType.STATE:
            obs["pixels"] = {c: self.render_camera(c) for c in CAMERAS}
        if self.obs_type is not ObsType.PIXELS_AGENT_POS:
            obs["environment_state"] = self.task_impl.environment_state(self.model, self.data)
        return obs

    def info(self) -> dict[str, Any]:
        """What `step` would report in `info` for the current state (`is_success` and the task's figures)."""
        return self._info(self._evaluate())

    def _evaluate(self) -> Evaluation:
        """The task's verdict; an episode that failed (see `failure`) is neither solved nor rewarded."""
        evaluation = self.task_impl.evaluate(self)
        if self._failure is None:
            return evaluation
        return Evaluation(success=False, reward=0.0, info=evaluation.info)

    def _info(self, evaluation: Evaluation) -> dict[str, Any]:
        info = {"is_success": bool(evaluation.success), **evaluation.info}
        if self._failure is not None:
            info["failure_reason"] = self._failure
        return info
