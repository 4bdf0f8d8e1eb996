"""End-effector IK: joint targets that bring the tool-centre point to a commanded pose (mink).

The one IK of the package: the env's `ee` actions, the scripted experts, teleop and augmentation all
solve on the arm the simulation runs (the built-in model, or the user's `--env.robot_model` MJCF; get
one from `JuicerEnv.ik` or `JuicerEnv.make_ik`). IK runs on a robot-only copy of the
arm so that solving never touches the simulation's state; the 5-DoF arms cannot reach every
orientation, so orientation is weighted below position and the solver settles on the closest
reachable pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_juicer.envs.robots import RobotSpec, robot_model_spec
from lerobot_juicer.transforms import make_pose, pose_distance


@dataclass(frozen=True)
class IKConfig:
    """How long the solver iterates, how it weighs orientation, and when an answer reaches a target."""

    iterations: int = 30
    # None: 0.5 for arms with 6+ joints, 0.1 for a 5-DoF wrist (which cannot hold every orientation).
    orientation_cost: float | None = None
    position_tol: float = 2e-3  # m: `reach` accepts an answer this close to the target position
    rotation_tol: float = np.deg2rad(4.0)  # rad: ... and this close to its orientation


class EndEffectorIK:
    """Differential IK iterated to convergence, on the arm model the env simulates."""

    def __init__(
        self, robot: RobotSpec, robot_model: str | Path | None = None, config: IKConfig = IKConfig()
    ):
        import mink

        self.robot = robot
        self.config = config
        self.model = robot_model_spec(robot, robot_model).compile()
        self.configuration = mink.Configuration(self.model)
        self.n_arm = len(robot.joints)
        orientation_cost = config.orientation_cost
        if orientation_cost is None:
            orientation_cost = 0.5 if self.n_arm >= 6 else 0.1
        self.frame_task = mink.FrameTask(
            "tcp", "site", position_cost=1.0, orientation_cost=orientation_cost, lm_damping=1e-3
        )
        self.posture_task = mink.PostureTask(self.model, cost=1e-3)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self._qadr = np.array([self.model.joint(n).qposadr[0] for n in robot.motor_names])
        self._mink = mink

    def solve(self, q_sim: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Arm joint targets (sim units, motor order without the gripper) for a tcp pose in the base frame,
        iterated from `q_sim` (all motors): the closest pose the arm reaches, reached or not."""
        mink = self._mink
        q = self.model.qpos0.copy()
        q[self._qadr] = q_sim
        self.configuration.update(q)
        self.posture_task.set_target(q)
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), np.asarray(position))
        self.frame_task.set_target(target)
        dt = 0.05
        for _ in range(self.config.iterations):
            vel = mink.solve_ik(
                self.configuration,
                [self.frame_task, self.posture_task],
                dt,
                solver="daqp",
                damping=1e-4,
                limits=self.limits,
            )
            self.configuration.integrate_inplace(vel, dt)
            err = self.frame_task.compute_error(self.configuration)
            if np.linalg.norm(err[:3]) < 5e-4 and np.linalg.norm(err[3:]) < 5e-3:
                break
        return self.configuration.q[self._qadr[:-1]].copy()

    def forward(self, q_sim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tcp position and rotation matrix for sim joint values (motor order)."""
        q = self.model.qpos0.copy()
        q[self._qadr] = q_sim
        self.configuration.update(q)
        pose = self.configuration.get_transform_frame_to_world("tcp", "site")
        return pose.translation(), pose.rotation().as_matrix()

    def pose(self, q_arm: np.ndarray) -> np.ndarray:
        """Tcp pose (4×4, base = world frame) at arm joint values (sim units, without the gripper)."""
        return make_pose(*self.forward(np.append(q_arm, 0.0)))

    def reach(self, target: np.ndarray, seeds: list[np.ndarray]) -> np.ndarray | None:
        """Arm joints that put the tcp at `target` (4×4) within the config's tolerances, from the first seed
        (arm joints) that gets there; None when none does."""
        for seed in seeds:
            q = self.solve(np.append(seed, 0.0), target[:3, 3], target[:3, :3])
            dp, dr = pose_distance(self.pose(q), target)
            if dp <= self.config.position_tol and dr <= self.config.rotation_tol:
                return q
        return None
