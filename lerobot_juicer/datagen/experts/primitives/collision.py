"""Collision checking of robot configurations on a scratch `MjData`, optionally carrying a part.

The planner, the grasp filter and the tests all ask the same question — does this configuration
touch anything it should not? — so it is answered once, here. The scratch data is a snapshot of the
scene (parts where they are now); the simulation's own data is never touched. A grasped part moves
rigidly with the hand: its free joint is set from the tcp pose and the grasp transform before the
collision pass. Contacts that are intended (fingers on the held or grasped part, the held part on its
socket during insertion) are listed as allowed pairs of groups.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from lerobot_juicer.envs.naming import ROBOT_PREFIX
from lerobot_juicer.envs.robots import RobotSpec
from lerobot_juicer.envs.tasks.base import PART_PREFIX
from lerobot_juicer.transforms import make_pose, quat_wxyz

ROBOT = "robot"
FINGERS = "fingers"
WORLD = "world"  # the table and anything else fixed to the world body
FINGER_GEOMS = ("fixed_jaw", "moving_jaw", "left_finger", "right_finger")


@dataclass(frozen=True)
class HeldPart:
    """A part rigidly attached to the tcp: `tcp_from_part` is its pose in the tcp frame."""

    name: str
    tcp_from_part: np.ndarray


@dataclass(frozen=True)
class CollisionQuery:
    """What is attached and which group pairs may touch (unordered pairs of group names), and how deep
    (m) an allowed pair may overlap: a touch, not a finger inside the part."""

    held: HeldPart | None = None
    allowed: frozenset[frozenset[str]] = field(default_factory=frozenset)
    touch_depth: float = float("inf")

    @staticmethod
    def allowing(
        held: HeldPart | None, *pairs: tuple[str, str], touch_depth: float = float("inf")
    ) -> CollisionQuery:
        return CollisionQuery(held, frozenset(frozenset(p) for p in pairs), touch_depth)


class CollisionChecker:
    """Validity of joint configurations (sim units, motor order incl. the gripper) in the env's scene."""

    def __init__(self, model: mujoco.MjModel, robot: RobotSpec, penetration_tol: float = 2e-4):
        self.model = model
        self.robot = robot
        self.data = mujoco.MjData(model)
        self.penetration_tol = penetration_tol
        self._qadr = np.array([model.joint(ROBOT_PREFIX + n).qposadr[0] for n in robot.motor_names])
        self._tcp = model.site(ROBOT_PREFIX + "tcp").id
        self._mirror = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + "gripper_mirror")
        self._scene_qpos = model.qpos0.copy()
        self._group_of_geom = np.array([self._group(g) for g in range(model.ngeom)], dtype=object)

    def _group(self, geom: int) -> str:
        name = self.model.geom(geom).name
        if any(name == ROBOT_PREFIX + f for f in FINGER_GEOMS):
            return FINGERS
        body = self.model.body(self.model.geom_bodyid[geom]).name
        if body.startswith(ROBOT_PREFIX):
            return ROBOT
        if body.startswith(PART_PREFIX):
            return body[len(PART_PREFIX) :]
        return WORLD

    def sync(self, data: mujoco.MjData) -> None:
        """Copy the scene (part poses, mocap fixtures) from the simulation's data."""
        self._scene_qpos = data.qpos.copy()
        self.data.qpos[:] = data.qpos
        self.data.mocap_pos[:] = data.mocap_pos
        self.data.mocap_quat[:] = data.mocap_quat

    def set_configuration(self, q: np.ndarray, held: HeldPart | None = None) -> None:
        """Pose the arm (and the held part with it) and update geom poses; other parts stay as synced."""
        self.data.qpos[:] = self._scene_qpos
        self.data.qpos[self._qadr] = q
        if self._mirror >= 0:
            self.data.qpos[self.model.jnt_qposadr[self._mirror]] = q[-1]
        mujoco.mj_kinematics(self.model, self.data)
        if held is not None:
            world_from_part = self.tcp_pose() @ held.tcp_from_part
            adr = self.model.joint(PART_PREFIX + held.name).qposadr[0]
            self.data.qpos[adr : adr + 3] = world_from_part[:3, 3]
            self.data.qpos[adr + 3 : adr + 7] = quat_wxyz(world_from_part)
            mujoco.mj_kinematics(self.model, self.data)

    def tcp_pose(self) -> np.ndarray:
        return make_pose(self.data.site_xpos[self._tcp], self.data.site_xmat[self._tcp].reshape(3, 3))

    def collisions(self, q: np.ndarray, query: CollisionQuery = CollisionQuery()) -> list[tuple[str, str]]:
        """Group pairs in unintended contact at `q` (empty when the configuration is valid)."""
        self.set_configuration(q, query.held)
        mujoco.mj_collision(self.model, self.data)
        n = self.data.ncon
        if n == 0:
            return []
        geoms, dist = self.data.contact.geom[:n], self.data.contact.dist[:n]
        moving = {ROBOT, FINGERS} | ({query.held.name} if query.held else set())
        out = []
        for (g1, g2), d in zip(geoms, dist, strict=True):
            a, b = self._group_of_geom[g1], self._group_of_geom[g2]
            if d >= -self.penetration_tol or (a not in moving and b not in moving):
                continue  # parts resting on the table are the scene's business, not the plan's
            if {a, b} <= {ROBOT, FINGERS} or (frozenset((a, b)) in query.allowed and d >= -query.touch_depth):
                continue
            if query.held is not None and {a, b} == {FINGERS, query.held.name}:
                continue  # the grip itself
            out.append((a, b))
        return out

    def is_valid(self, q: np.ndarray, query: CollisionQuery = CollisionQuery()) -> bool:
        return not self.collisions(q, query)

    def part_is_free(self, part: str, world_from_part: np.ndarray) -> bool:
        """Whether a free part posed at `world_from_part`, the scene as synced, stays clear of everything
        but the robot (which is about to move): a cheap test of a goal pose before any IK."""
        return not len(self.part_penetrations(part, world_from_part))

    def part_penetrations(self, part: str, world_from_part: np.ndarray) -> np.ndarray:
        """The part's overlaps with everything but the robot, posed at `world_from_part` in the scene as
        synced: one row per contact, the direction (world, unit) that moves the part out of it times the
        depth (m). Empty when the part is free."""
        self.data.qpos[:] = self._scene_qpos
        adr = self.model.joint(PART_PREFIX + part).qposadr[0]
        self.data.qpos[adr : adr + 3] = world_from_part[:3, 3]
        self.data.qpos[adr + 3 : adr + 7] = quat_wxyz(world_from_part)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)
        n = self.data.ncon
        out = []
        for i in range(n):
            contact = self.data.contact[i]
            a, b = self._group_of_geom[contact.geom[0]], self._group_of_geom[contact.geom[1]]
            if part in (a, b) and contact.dist < -self.penetration_tol and not {a, b} & {ROBOT, FINGERS}:
                normal = contact.frame[:3]  # from the first geom to the second
                out.append((normal if b == part else -normal) * -contact.dist)
        return np.asarray(out).reshape(-1, 3)
