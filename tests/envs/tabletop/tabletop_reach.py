"""Feasibility checks shared by the tabletop domain tests: can the arm bring its tcp to a grasp pose and the
pre-grasp pose behind it, and how wide an object does its open hand take at the tcp."""

from __future__ import annotations

import mujoco
import numpy as np

from lerobot_juicer.envs.ik import IKConfig
from lerobot_juicer.envs.robots import build_robot_spec
from lerobot_juicer.transforms import make_pose

FINGER_GEOMS = ("fixed_jaw", "moving_jaw", "left_finger", "right_finger")
REACH_TOL = 5e-3  # m
PREGRASP = 0.05  # m at ScalingUp's scale, back along the approach
N_RANDOM_SEEDS = 6


def tcp_rotation(approach, closing) -> np.ndarray:
    """The tcp frame (x closing, z approach) for an approach direction and a closing direction."""
    z = np.asarray(approach, float) / np.linalg.norm(approach)
    x = np.asarray(closing, float) - z * (z @ closing)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def pitched(heading, pitch_deg: float) -> np.ndarray:
    """A unit approach with horizontal `heading` (xy), tilted `pitch_deg` below the horizontal."""
    h = np.array([heading[0], heading[1], 0.0]) / np.linalg.norm(heading[:2])
    p = np.deg2rad(pitch_deg)
    return np.cos(p) * h + np.array([0.0, 0.0, -np.sin(p)])


def radial_candidates(point, pitches) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Approaches in the vertical plane through the base and `point` (the ones a 5-DoF wrist can take),
    tilted `pitches` degrees below the horizontal, closing horizontally across that plane."""
    heading = np.asarray(point[:2], float) / np.linalg.norm(point[:2])
    across = np.array([-heading[1], heading[0], 0.0])
    return [(f"pitch {p}", pitched(heading, p), across) for p in pitches]


def ik_seeds(env, n: int = N_RANDOM_SEEDS) -> list[np.ndarray]:
    """The home configuration and `n` seeded random ones within the joint limits (arm joints, sim units)."""
    n_arm = len(env.robot.joints)
    limits = env.robot.sim_ranges[:n_arm]
    rng = np.random.default_rng(0)
    home = env.robot.to_sim(np.asarray(env.robot.home, float))[:n_arm]
    return [home] + [rng.uniform(limits[:, 0], limits[:, 1]) for _ in range(n)]


def reach_grasp(env, ik, seeds, position, candidates, scale: float) -> str | None:
    """The label of the first candidate (label, approach, closing) whose grasp pose at `position` and
    pre-grasp pose behind it (either closing sign) the arm reaches within 5 mm; None when none does."""
    for label, approach, closing in candidates:
        for sign in (1.0, -1.0):
            rotation = tcp_rotation(approach, sign * np.asarray(closing, float))
            grasp = make_pose(np.asarray(position, float), rotation)
            pre = make_pose(grasp[:3, 3] - PREGRASP * scale * rotation[:, 2], rotation)
            q_pre = ik.reach(pre, seeds)
            if q_pre is not None and ik.reach(grasp, [q_pre, *seeds]) is not None:
                return label
    return None


def make_reach_ik(env):
    return env.make_ik(IKConfig(iterations=100, position_tol=REACH_TOL))


def jaw_width(robot) -> float:
    """The widest object the open hand takes at the tcp: the largest finger-to-finger distance along the
    closing axis through the tcp over the gripper's range."""
    model = build_robot_spec(robot).compile()
    data = mujoco.MjData(model)
    fingers = [g for g in range(model.ngeom) if model.geom(g).name in FINGER_GEOMS]
    grip = model.joint("gripper")
    mirror = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "gripper_mirror")
    site = model.site("tcp").id
    widest = 0.0
    for q in np.linspace(*grip.range, 105):
        data.qpos[:] = 0.0
        data.qpos[grip.qposadr[0]] = q
        if mirror >= 0:
            data.qpos[model.jnt_qposadr[mirror]] = q
        mujoco.mj_forward(model, data)
        point, closing = data.site_xpos[site], data.site_xmat[site].reshape(3, 3)[:, 0]
        sides = [_ray(model, data, fingers, point, sign * closing) for sign in (1.0, -1.0)]
        if None not in sides:
            widest = max(widest, sum(sides))
    return widest


def _ray(model, data, geoms, point, direction) -> float | None:
    hits = [
        mujoco.mju_rayGeom(
            data.geom_xpos[g], data.geom_xmat[g], model.geom_size[g], point, direction, model.geom_type[g]
        )
        for g in geoms
    ]
    hits = [h for h in hits if h >= 0]
    return min(hits) if hits else None
