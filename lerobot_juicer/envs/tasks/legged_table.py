"""A tabletop and round legs that go into sockets on it: FurnitureBench's square table in parametric
primitives scaled to small arms, shared by `one_leg` (one leg) and `square_table` (four).

Each leg is a cylinder, each socket a ring of boxes on the tabletop with a 1–2 mm radial clearance, and the
tabletop rests against a fixed corner fixture so that pushing a leg in does not slide it away. A plain
round leg has no top or bottom: it counts as inserted either end first, and with `screw=True` it has one
thread per end into its socket. The legs lie on the arm's side of the tabletop, diagonal to the reach.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lerobot_juicer.envs.tasks.assembly import Assembly, AssemblyTask, Symmetry
from lerobot_juicer.envs.tasks.base import RANDOMNESS_SCALE, PartInfo, Randomness, scatter, yaw_quat
from lerobot_juicer.envs.tasks.geometry import add_box, add_cylinder, add_part_body, add_ring_socket, quat_mul
from lerobot_juicer.envs.tasks.screw import Thread

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec

LEG_RADIUS, LEG_HALF_LENGTH = 0.008, 0.035
TOP_HALF = (0.045, 0.045, 0.006)
SOCKET_HEIGHT, SOCKET_WALL = 0.012, 0.004
WOOD = (0.78, 0.6, 0.4, 1)
LEG_YAW = np.pi / 4  # nominal heading of a lying leg: diagonal, 45° off the reach direction
LEG_ROOM = 0.012  # m between a lying leg and the tabletop's edge: a finger must fit down beside the leg


class LeggedTable(AssemblyTask):
    """Subclasses name their legs and sockets in `legs`: leg name → (its socket's centre on the tabletop,
    from the tabletop's centre; the leg's slot in the row of lying legs along the arm's reach, in
    `row_spacing` units from the row's centre), in the order the legs are assembled."""

    legs: ClassVar[dict[str, tuple[tuple[float, float], float]]] = {}
    # m between neighbouring slots per randomness level: parallel legs (low) lie closer than legs whose
    # headings are drawn independently over a half turn (high).
    row_spacing: ClassVar[dict[Randomness, float]] = {
        Randomness.LOW: 0.065,
        Randomness.MED: 0.075,
        Randomness.HIGH: 0.09,
    }

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.legs:
            cls.parts = [
                *(PartInfo(name, "leg", movable=True) for name in cls.legs),
                PartInfo("tabletop", "tabletop", movable=True),
                PartInfo("fixture", "fixture", movable=False),
            ]
            cls.assemblies = [
                Assembly(
                    name, "tabletop", (*socket, TOP_HALF[2] + LEG_HALF_LENGTH), symmetry=Symmetry.CYLINDER
                )
                for name, (socket, _) in cls.legs.items()
            ]

    @staticmethod
    def socket_name(leg: str) -> str:
        return "socket" if leg == "leg" else f"socket_{leg}"

    def thread_specs(self) -> list[Thread]:
        """One thread per end of each leg into its socket, seated with the leg 0.5 mm above the tabletop."""
        return [
            Thread(
                name=f"{self.socket_name(leg)}_{end}",
                male=leg,
                female="tabletop",
                mouth=(*socket, TOP_HALF[2] + SOCKET_HEIGHT),
                axis=(0.0, 0.0, -1.0),
                tip=LEG_HALF_LENGTH,
                seat_depth=SOCKET_HEIGHT - 0.0005,
                tip_first=end,
                max_offset=max(self.clearance, 0.001),
            )
            for leg, (socket, _) in self.legs.items()
            for end in ("-z", "+z")
        ]

    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:

        for name in self.legs:
            leg = add_part_body(spec.worldbody, name, movable=True)
            add_cylinder(leg, LEG_RADIUS, LEG_HALF_LENGTH, rgba=WOOD, mass=0.02, name=name)
        top = add_part_body(spec.worldbody, "tabletop", movable=True)
        add_box(top, TOP_HALF, rgba=(0.85, 0.72, 0.55, 1), mass=0.15, name="tabletop")
        for socket, _ in self.legs.values():
            add_ring_socket(
                top,
                (*socket, TOP_HALF[2]),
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
        top_pos = c + [0.0, 0.5 * robot.workspace_radius, TOP_HALF[2]]
        # The tabletop sits in its fixture; only the legs are scattered.
        poses = {
            "tabletop": (top_pos, np.array([1.0, 0, 0, 0])),
            "fixture": (top_pos - [0, 0, TOP_HALF[2]], np.array([1.0, 0, 0, 0])),
        }
        spacing = self.row_spacing[Randomness(randomness)]
        for name, (_, slot) in self.legs.items():
            poses[name] = lying_leg(robot, rng, randomness, c[0] + slot * spacing, top_pos[1] - TOP_HALF[1])
        return poses


def lying_leg(
    robot: RobotSpec,
    rng: np.random.Generator,
    randomness: Randomness,
    x: float,
    front_edge: float,
    half_length: float = LEG_HALF_LENGTH,
    radius: float = LEG_RADIUS,
    turn: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A leg lying on the table at `x`, its axis along world −y turned `LEG_YAW` (+ `turn`, rad: a leg
    with a top and a bottom chooses which end points where), scattered in front of a tabletop edge at
    y = `front_edge` with `LEG_ROOM` to spare at any scatter: the tabletop is the same size for every arm
    while the scatter scales with the arm, so a fraction of the reach put the Koch's leg inside the
    tabletop at every reset."""
    y = lying_leg_y(robot, randomness, front_edge, half_length, radius)
    pos, yaw = scatter(np.array([x, y, radius]), robot, rng, randomness)
    lying = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # axis along world −y
    # Diagonal to the arm's reach, not along it: a 5-DoF wrist that picks a leg pointing straight away
    # from its base needs a half turn of wrist roll to stand it up, beyond the SO arms' range.
    return pos, quat_mul(yaw_quat(yaw + LEG_YAW + turn), lying)


def lying_leg_y(
    robot: RobotSpec,
    randomness: Randomness,
    front_edge: float,
    half_length: float = LEG_HALF_LENGTH,
    radius: float = LEG_RADIUS,
) -> float:
    """Where `lying_leg` centres a leg in y before its scatter."""
    frac, yaw_deg = RANDOMNESS_SCALE[randomness]
    return (
        front_edge - LEG_ROOM - leg_half_width(yaw_deg, half_length, radius) - frac * robot.workspace_radius
    )


def beside_lying_leg(
    robot: RobotSpec,
    rng: np.random.Generator,
    randomness: Randomness,
    x: float,
    front_edge: float,
    half_length: float,
    leg_radius: float,
    radius: float,
    height: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A round part of `radius` standing with its origin at `height`, on the arc through the nominal
    centre of a `lying_leg` (at `x`, same extents) about the arm's base, so as far out as the leg wherever
    the arm's reach band is; turned away from the tabletop until `LEG_ROOM` is left between them at any
    heading and scatter of either. Scattered as the leg is."""
    frac, _ = RANDOMNESS_SCALE[randomness]
    leg_nominal = np.array([x, lying_leg_y(robot, randomness, front_edge, half_length, leg_radius)])
    gap = half_length + leg_radius + LEG_ROOM + radius + 2 * frac * robot.workspace_radius
    arm_reach = float(np.linalg.norm(leg_nominal))
    angle = np.arctan2(leg_nominal[1], leg_nominal[0]) - 2 * np.arcsin(gap / (2 * arm_reach))
    nominal = [arm_reach * np.cos(angle), arm_reach * np.sin(angle), height]
    pos, yaw = scatter(np.array(nominal), robot, rng, randomness)
    return pos, yaw_quat(yaw)


def leg_half_width(yaw_deg: float, half_length: float = LEG_HALF_LENGTH, radius: float = LEG_RADIUS) -> float:
    """A lying leg's largest half extent along the tabletop's depth (y), over its scattered headings."""
    headings = LEG_YAW + np.deg2rad(np.linspace(-yaw_deg, yaw_deg, 181))
    return float(np.max(half_length * np.abs(np.sin(headings)) + radius * np.abs(np.cos(headings))))
