"""End-effector control: joint targets that bring the tool-centre point to a commanded pose (mink).

IK runs on a robot-only copy of the arm so that solving never touches the simulation's state; the
5-DoF arms cannot reach every orientation, so orientation is weighted below position and the
solver settles on the closest reachable pose.
"""

from __future__ import annotations

import numpy as np

from lerobot_juicer.envs.robots import RobotSpec, robot_model_spec
from lerobot_juicer.transforms import matrix_to_rot6d, rot6d_to_matrix  # noqa: F401  (the ee action's rotation)


class EndEffectorIK:
    """Differential IK iterated to convergence for one target per control step."""

    def __init__(
        self,
        robot: RobotSpec,
        iterations: int = 30,
        orientation_cost: float | None = None,
        robot_model: str | None = None,
    ):
        import mink

        self.robot = robot
        self.model = robot_model_spec(robot, robot_model).compile()
        self.configuration = mink.Configuration(self.model)
        n_arm = len(robot.joints)
        if orientation_cost is None:  # a 5-DoF wrist cannot hold every orientation: let position win
            orientation_cost = 0.5 if n_arm >= 6 else 0.1
        self.frame_task = mink.FrameTask(
            "tcp", "site", position_cost=1.0, orientation_cost=orientation_cost, lm_damping=1e-3
        )
        self.posture_task = mink.PostureTask(self.model, cost=1e-3)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.iterations = iterations
        self._qadr = np.array([self.model.joint(n).qposadr[0] for n in robot.motor_names])
        self._mink = mink

    def solve(self, q_sim: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Arm joint targets (sim units, motor order without the gripper) for a tcp pose in the base frame."""
        mink = self._mink
        q = self.model.qpos0.copy()
        q[self._qadr] = q_sim
        self.configuration.update(q)
        self.posture_task.set_target(q)
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), np.asarray(position))
        self.frame_task.set_target(target)
        dt = 0.05
        for _ in range(self.iterations):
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
