"""`JuicerSim`: the MuJoCo world as a LeRobot follower arm.

Every LeRobot script that drives a follower (`lerobot-teleoperate`, `-record`, `-replay`, `-rollout`)
drives this one the same way: `get_observation()` returns `<motor>.pos` in the real follower's units and
one (h, w, 3) uint8 image per camera; `send_action()` takes `<motor>.pos` joint targets (motors left out
hold their target, as on the real bus), steps the physics by one control period (1/`fps` s) and returns
the targets it applied. Simulated time therefore advances with LeRobot's control loop, one period per
action, however fast the loop really runs. Actions without `<motor>.pos` (LeRobot's keyboard and gamepad
teleoperators) move the tcp instead (`cartesian_input`).

Invariant: `sim_state` is the flat simulation state behind the latest observation; with `state_log` set,
every observation's state is written at disconnect, so a recorded episode can be reset and re-rendered.
"""

import json
import logging
import time
from functools import cached_property
from pathlib import Path

import numpy as np
from lerobot.lerobot_types import RobotAction, RobotObservation
from lerobot.robots.robot import Robot
from lerobot.robots.utils import ensure_safe_goal_position
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.robots.juicer_sim.cartesian_input import CartesianInput, is_cartesian
from lerobot_juicer.robots.juicer_sim.config_juicer_sim import JuicerSimConfig

logger = logging.getLogger(__name__)


class JuicerSim(Robot):
    """A simulated SO-100 / SO-101 / Koch follower in one of our tasks (see `JuicerSimConfig`)."""

    config_class = JuicerSimConfig
    name = "juicer_sim"

    def __init__(self, config: JuicerSimConfig):
        super().__init__(config)
        self.config = config
        self.arm = get_robot(config.robot)
        # Camera name -> (height, width); LeRobot's scripts only count these.
        self.cameras = dict.fromkeys(config.cameras, (config.camera_height, config.camera_width))
        self._env: JuicerEnv | None = None
        self._cartesian = CartesianInput()
        self._targets = np.zeros(len(self.arm.motor_names))
        self._next_seed = config.seed
        self._scene_seed = config.seed
        self._steps = 0
        self._scenes = 0
        self._solved_scenes = 0
        self._info: dict = {}
        self._connected_at = 0.0
        self._log: dict[str, list] = {"time": [], "state": [], "joints": [], "seed": []}

    # ------------------------------------------------------------------ features
    @property
    def _motors_ft(self) -> dict[str, type]:
        return {f"{m}.pos": float for m in self.arm.motor_names}

    @cached_property
    def observation_features(self) -> dict[str, type | tuple]:
        cams = {c: (h, w, 3) for c, (h, w) in self.cameras.items()}
        return {**self._motors_ft, **cams}

    @cached_property
    def action_features(self) -> dict[str, type]:
        return self._motors_ft

    # ------------------------------------------------------------------ lifecycle
    @property
    def is_connected(self) -> bool:
        return self._env is not None

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        """Build the world and draw the first scene (`seed`); a simulated arm needs no calibration."""
        c = self.config
        self._env = JuicerEnv(
            task=c.task,
            robot=c.robot,
            action_space="joint",
            obs_type="state",  # stepping renders nothing; cameras render in get_observation
            image_size=(c.camera_height, c.camera_width),
            fps=c.fps,
            randomness=c.randomness,
            terminate_on_success=False,
        )
        self._connected_at = time.perf_counter()
        self._new_scene()
        for cam in self.cameras:  # the first render creates the GL context: not inside a control period
            self._env.render_camera(cam)
        self.configure()
        logger.info(
            "%s connected: %s on %s, cameras %s at %dx%d, %d fps, seed %d. Instruction (--task / "
            "--dataset.single_task): %r",
            self,
            c.robot,
            c.task,
            ", ".join(c.cameras) or "none",
            c.camera_height,
            c.camera_width,
            c.fps,
            c.seed,
            self.task_description,
        )

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to do: simulated joints read the follower's calibrated units by construction."""

    def configure(self) -> None:
        """Nothing to configure: gains and limits are part of the simulated arm."""

    @check_if_not_connected
    def disconnect(self) -> None:
        wall = time.perf_counter() - self._connected_at
        logger.info(
            "%s: %d control steps, %.2f s simulated in %.2f s wall; %d scene(s), task solved in %d. %s",
            self,
            self._steps,
            self._steps / self.config.fps,
            wall,
            self._scenes,
            self._solved_scenes,
            self._verdict(),
        )
        if self.config.state_log is not None:
            self._write_state_log(Path(self.config.state_log))
        self._env.close()
        self._env = None

    # ------------------------------------------------------------------ I/O
    @check_if_not_connected
    def get_observation(self) -> RobotObservation:
        env = self._env
        obs: RobotObservation = {
            f"{m}.pos": float(v) for m, v in zip(self.arm.motor_names, env.joint_positions(), strict=True)
        }
        for cam in self.cameras:
            obs[cam] = env.render_camera(cam)
        self._log["time"].append(float(env.data.time))
        self._log["state"].append(env.get_state())
        self._log["joints"].append(env.joint_positions())
        self._log["seed"].append(self._scene_seed)
        return obs

    @check_if_not_connected
    def send_action(self, action: RobotAction) -> RobotAction:
        """Apply joint targets (or a keyboard/gamepad action), step one control period, return the targets."""
        if is_cartesian(action):
            targets = self._cartesian.joint_target(self._env, action)
            goal = dict(zip(self.action_features, targets, strict=True))
        else:
            self._cartesian.forget()
            goal = self._joint_goal(action)
        index = {k: i for i, k in enumerate(self.action_features)}
        low, high = self.arm.real_ranges[:, 0], self.arm.real_ranges[:, 1]
        for key, value in goal.items():
            i = index[key]
            if np.isfinite(value):  # a NaN target holds the joint where it was commanded
                self._targets[i] = float(np.clip(value, low[i], high[i]))
        self._env.step(self._targets.copy())
        self._steps += 1
        self._after_step()
        return {key: float(self._targets[index[key]]) for key in goal}

    def _joint_goal(self, action: RobotAction) -> dict[str, float]:
        goal = {k: float(v) for k, v in action.items() if k.endswith(".pos")}
        unknown = sorted(set(goal) - set(self.action_features))
        if unknown:
            raise ValueError(
                f"{self} has no motors {unknown}; its action keys are: {', '.join(self.action_features)}"
            )
        if self.config.max_relative_target is not None:
            present = dict(zip(self.action_features, self._env.joint_positions(), strict=True))
            pairs = {k.removesuffix(".pos"): (v, present[k]) for k, v in goal.items()}
            safe = ensure_safe_goal_position(pairs, self._limit_per_motor())
            goal = {f"{m}.pos": v for m, v in safe.items()}
        return goal

    def _limit_per_motor(self) -> float | dict[str, float]:
        limit = self.config.max_relative_target
        return float(limit) if not isinstance(limit, dict) else {k: float(v) for k, v in limit.items()}

    # ------------------------------------------------------------------ the simulated world
    @property
    def env(self) -> JuicerEnv:
        """The simulation (connected robots only): for resets to a recorded `sim_state` or renders."""
        if self._env is None:
            raise RuntimeError(f"{self} is not connected")
        return self._env

    @property
    def sim_state(self) -> np.ndarray:
        """The flat simulation state now (`JuicerEnv.get_state`): reset to it with `env.set_state`."""
        return self.env.get_state()

    @property
    def task_description(self) -> str:
        """The task's instruction: what `--task` / `--dataset.single_task` must say for a policy."""
        if self._env is not None:
            return self._env.task_description
        from lerobot_juicer.envs.tasks import get_task_class

        return get_task_class(self.config.task)().description

    @property
    def info(self) -> dict:
        """The task's verdict after the latest action (`is_success` and the task's figures)."""
        return dict(self._info)

    @property
    def scene_seed(self) -> int:
        """The seed the current scene was drawn with."""
        return self._scene_seed

    def reset_scene(self, seed: int | None = None) -> None:
        """Draw a new scene: `seed`, or the one after the previous scene's."""
        if seed is not None:
            self._next_seed = seed
        self._new_scene()

    def _new_scene(self) -> None:
        self._scene_seed = self._next_seed
        self._next_seed += 1
        self._env.reset(seed=self._scene_seed)
        self._targets = np.asarray(self.arm.home, dtype=np.float64).copy()
        self._cartesian.forget()
        self._info = self._env.info()
        self._scenes += 1

    def _after_step(self) -> None:
        was_solved = bool(self._info.get("is_success"))
        self._info = self._env.info()
        failure = self._env.failure
        if self._info["is_success"] and not was_solved:
            self._solved_scenes += 1
            logger.info(
                "%s: task solved at t=%.2f s (scene seed %d)", self, self._env.data.time, self._scene_seed
            )
        if failure is not None:
            logger.warning("%s: %s; drawing a new scene", self, failure)
            self._new_scene()
        elif self.config.episode_s is not None and self._env.data.time >= self.config.episode_s - 1e-9:
            self._new_scene()

    def _verdict(self) -> str:
        if self._info.get("is_success"):
            return "The last scene is solved."
        figures = {k: v for k, v in self._info.items() if k != "is_success"}
        return f"The last scene is not solved ({figures or 'no figures'})."

    def _write_state_log(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        env_kwargs = {
            "task": self.config.task,
            "robot": self.config.robot,
            "image_size": [self.config.camera_height, self.config.camera_width],
            "fps": self.config.fps,
            "randomness": self.config.randomness,
        }
        log = self._log
        with open(path, "wb") as f:
            np.savez(
                f,
                time=np.asarray(log["time"], dtype=np.float64),
                state=np.asarray(log["state"], dtype=np.float64).reshape(len(log["state"]), -1),
                joints=np.asarray(log["joints"], dtype=np.float64).reshape(len(log["joints"]), -1),
                seed=np.asarray(log["seed"], dtype=np.int64),
                env=np.asarray(json.dumps(env_kwargs)),
            )
        logger.info("%s: %d simulation states written to %s", self, len(log["time"]), path)
