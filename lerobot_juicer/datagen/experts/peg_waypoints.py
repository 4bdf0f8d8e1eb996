"""A plain end-effector waypoint expert for `peg_in_hole` (above the peg, down, close, lift, over the hole,
down, open, back up), turned into joint targets by the env's IK: the quickstart's expert, cheap and planner-free."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_juicer.transforms import matrix_to_rot6d

# m, tcp above the hole block where the peg is let go: its bottom a few millimetres into the hole, so the
# walls straighten a peg tilted in the jaws as it drops; pushed deeper, a tilted peg wedges.
RELEASE_HEIGHT = 0.052
RETREAT = 0.04  # m straight up with the jaws open after the release, clear of the peg's top
# Gripper pointing down, fingers closing along world +y.
GRASP_ROTATION = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def peg_in_hole_waypoints(env, open_gripper: float = 60.0) -> tuple[np.ndarray, int]:
    """End-effector actions (xyz, 6-D rotation, gripper) that pick the peg, drop it into the hole and back
    away, and the step where, held still over the hole, the peg is lined up with it again."""
    from lerobot_juicer.envs.tasks.peg_in_hole import PEG_HALF

    poses = env.part_poses()
    g = env.robot.gripper
    # A jaw gripper closes against its fixed jaw: aim the tcp so that the peg's face meets that jaw.
    shift = np.array([0.0, g.closed_gap / 2 - PEG_HALF[0] - 0.0005, 0.0])
    peg, hole = poses["peg"][0] + shift, poses["hole_block"][0] + shift
    grasp_z = peg[2] + PEG_HALF[2] - 0.012
    r6 = matrix_to_rot6d(GRASP_ROTATION)
    plan: list[np.ndarray] = []
    current = env.ee_pose()
    pos, grip = current[:3], 30.0

    def move(target, gripper, steps):
        nonlocal pos, grip
        for k in range(1, steps + 1):
            a = k / steps
            plan.append(
                np.concatenate([pos + a * (np.asarray(target) - pos), r6, [grip + a * (gripper - grip)]])
            )
        pos, grip = np.asarray(target, float), gripper

    move(peg + [0, 0, 0.07], open_gripper, 30)
    move([peg[0], peg[1], grasp_z], open_gripper, 30)
    move([peg[0], peg[1], grasp_z], 0.0, 15)
    move(peg + [0, 0, 0.09], 0.0, 30)
    move(hole + [0, 0, 0.09], 0.0, 40)
    move(hole + [0, 0, 0.09], 0.0, 10)  # come to rest: a moving hand lags its targets
    descent = len(plan)
    move(hole + [0, 0, RELEASE_HEIGHT], 0.0, 45)
    move(hole + [0, 0, RELEASE_HEIGHT], open_gripper, 15)
    move(hole + [0, 0, RELEASE_HEIGHT + RETREAT], open_gripper, 20)
    return np.array(plan), descent


class PegWaypointExpert:
    """The waypoint script as an `Expert`: each end-effector waypoint becomes a joint target through IK.

    Held still over the hole, it lines the peg's bottom up with the hole from where the peg really is:
    the peg tilts a few degrees in the jaws and the hand tracks its targets to about a millimetre, while
    the hole leaves 0.75 mm a side, so the open-loop script landed some pegs on the rim.
    """

    def reset(self, env, rng) -> None:
        self.env, self.i = env, 0
        self.plan, self.align_at = peg_in_hole_waypoints(env)

    def act(self, observation):
        from lerobot_juicer.transforms import rot6d_to_matrix

        if self.i >= len(self.plan):
            return None
        if self.i == self.align_at:
            self.plan[self.i :, :2] += _peg_bottom_off_hole(self.env)
        ee = self.plan[self.i]
        self.i += 1
        return self.env.joint_target_for_pose(ee[:3], rot6d_to_matrix(ee[3:9]), ee[-1])


def _peg_bottom_off_hole(env) -> np.ndarray:
    """How far (xy) the peg's bottom face is from the hole's axis: a tilted peg's centre misleads."""
    from lerobot_juicer.envs.tasks.peg_in_hole import PEG_HALF
    from lerobot_juicer.transforms import pose_from_quat

    poses = env.part_poses()
    peg = pose_from_quat(*poses["peg"])
    bottom = peg[:3, 3] - peg[:3, 2] * PEG_HALF[2]
    return (poses["hole_block"][0] - bottom)[:2]


@dataclass(frozen=True)
class PegWaypointFactory:
    def __call__(self, env) -> PegWaypointExpert:
        return PegWaypointExpert()
