"""`one_leg`: grasp a table leg lying on the table, stand it up and insert it into the tabletop socket.

FurnitureBench's one_leg, in parametric primitives scaled to small arms: the leg is a cylinder, the
socket a ring of boxes on the tabletop with a 1–2 mm radial clearance, and the tabletop rests
against a fixed corner fixture so that pushing the leg in does not slide it away. The plain round
leg has no top or bottom: it counts as inserted either end first.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.assembly import Assembly, AssemblyTask, Symmetry
from lerobot_juicer.envs.tasks.base import (
    RANDOMNESS_SCALE,
    PartInfo,
    Randomness,
    register_task,
    scatter,
    yaw_quat,
)
from lerobot_juicer.envs.tasks.geometry import PART_FRICTION, add_box, add_part_body, add_ring_socket
from lerobot_juicer.envs.tasks.screw import Thread

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec

LEG_RADIUS, LEG_HALF_LENGTH = 0.008, 0.035
TOP_HALF = (0.045, 0.045, 0.006)
SOCKET_AT = (0.022, 0.022)  # socket centre on the tabletop, from its centre
SOCKET_HEIGHT, SOCKET_WALL = 0.012, 0.004
WOOD = (0.78, 0.6, 0.4, 1)
LEG_YAW = np.pi / 4  # nominal heading of the lying leg: diagonal, 45° off the reach direction
LEG_ROOM = 0.012  # m between the lying leg and the tabletop's edge: a finger must fit down beside the leg


@register_task("one_leg", "OneLeg")
class OneLeg(AssemblyTask):
    episode_seconds = 40.0
    screw_seconds = 30.0
    parts = [
        PartInfo("leg", "leg", movable=True),
        PartInfo("tabletop", "tabletop", movable=True),
        PartInfo("fixture", "fixture", movable=False),
    ]
    assemblies = [
        Assembly("leg", "tabletop", (*SOCKET_AT, TOP_HALF[2] + LEG_HALF_LENGTH), symmetry=Symmetry.CYLINDER)
    ]

    def thread_specs(self) -> list[Thread]:
        """One thread per leg end into the socket, seated with the leg 0.5 mm above the tabletop."""
        mouth = (*SOCKET_AT, TOP_HALF[2] + SOCKET_HEIGHT)
        return [
            Thread(
                name=f"socket_{end}",
                male="leg",
                female="tabletop",
                mouth=mouth,
                axis=(0.0, 0.0, -1.0),
                tip=LEG_HALF_LENGTH,
                seat_depth=SOCKET_HEIGHT - 0.0005,
                tip_first=end,
                max_offset=max(self.clearance, 0.001),
            )
            for end in ("-z", "+z")
        ]

    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:
        import mujoco

        leg = add_part_body(spec.worldbody, "leg", movable=True)
        leg.add_geom(
            name="leg",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[LEG_RADIUS, LEG_HALF_LENGTH, 0],
            rgba=list(WOOD),
            mass=0.02,
            friction=PART_FRICTION,
            condim=4,
        )
        top = add_part_body(spec.worldbody, "tabletop", movable=True)
        add_box(top, TOP_HALF, rgba=(0.85, 0.72, 0.55, 1), mass=0.15, name="tabletop")
        add_ring_socket(
            top,
            (*SOCKET_AT, TOP_HALF[2]),
            LEG_RADIUS + self.clearance / 2,
            SOCKET_WALL,
            SOCKET_HEIGHT,
            rgba=(0.4, 0.3, 0.25, 1),
            mass=0.002,
        )
        fixture = add_part_body(spec.worldbody, "fixture", movable=False)
        # Two low walls behind and beside the tabletop's resting place (the fixture body sits at its corner).
        add_box(
            fixture,
            (TOP_HALF[0] + 0.01, 0.005, 0.01),
            (0, TOP_HALF[1] + 0.006, 0.01),
            rgba=(0.3, 0.3, 0.35, 1),
        )
        add_box(
            fixture,
            (0.005, TOP_HALF[1] + 0.01, 0.01),
            (-TOP_HALF[0] - 0.006, 0, 0.01),
            rgba=(0.3, 0.3, 0.35, 1),
        )

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        c = np.array([*robot.workspace_center, 0.0])
        r = robot.workspace_radius
        top_pos = c + [0.0, 0.5 * r, TOP_HALF[2]]
        # The tabletop sits in its fixture; only the leg is scattered, in front of the tabletop's edge by
        # LEG_ROOM at any scatter: the tabletop is the same size for every arm while the scatter scales with
        # the arm, so a fraction of the reach put the Koch's leg inside the tabletop at every reset.
        frac, yaw_deg = RANDOMNESS_SCALE[randomness]
        leg_y = top_pos[1] - TOP_HALF[1] - LEG_ROOM - _leg_half_width(yaw_deg) - frac * r
        leg_pos, leg_yaw = scatter(np.array([c[0], leg_y, LEG_RADIUS]), robot, rng, randomness)
        lying = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # axis along world y
        # Diagonal to the arm's reach, not along it: a 5-DoF wrist that picks a leg pointing straight
        # away from its base needs a half turn of wrist roll to stand it up, beyond the SO arms' range.
        leg_quat = _mul(yaw_quat(leg_yaw + LEG_YAW), lying)
        return {
            "tabletop": (top_pos, np.array([1.0, 0, 0, 0])),
            "fixture": (top_pos - [0, 0, TOP_HALF[2]], np.array([1.0, 0, 0, 0])),
            "leg": (leg_pos, leg_quat),
        }


def _leg_half_width(yaw_deg: float) -> float:
    """The lying leg's largest half extent along the tabletop's depth (y), over its scattered headings."""
    headings = LEG_YAW + np.deg2rad(np.linspace(-yaw_deg, yaw_deg, 181))
    return float(np.max(LEG_HALF_LENGTH * np.abs(np.sin(headings)) + LEG_RADIUS * np.abs(np.cos(headings))))


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import mujoco

    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    return out
