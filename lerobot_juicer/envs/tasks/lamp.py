"""`lamp`: FurnitureBench's lamp in primitives scaled to small arms — a base standing in the corner
fixture with a socket in its cap, a bulb lying on its side that rolls when nudged, and a shade that goes
over the screwed-in bulb and rests on the base's cap.

The bulb is a stud, a collar, a neck and a glass sphere a little wider than the collar, so on its side it
rests tilted on sphere and collar (FurnitureSim's bulb: 8°, here 3°) and rolls when nudged. It goes in
stud first (with `screw=True` its stud has the socket's thread). It weighs 20 g (FurnitureSim's: 7 g at
twice the size): the thread's weld needs about a leg's mass (a 5.5 g bulb turned by 0.05 N·m left its
thread and flew off). The shade is a frustum shell open below,
standing on its wide rim; its narrow top carries a spider (three spokes and a finial), as a real shade's
fitting does, which is where the jaws take it, since a wall pinch puts a finger inside the shade, where
the bulb will be. Set down over the bulb it rests on the cap's rim, and, as FurnitureSim's hood, counts by
position only and only once the bulb is in.

Departure from FurnitureSim: its base starts loose and its scripted expert first pushes it into the
fixture; here it starts there, its square foot between the U's walls.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.assembly import Assembly, AssemblyTask, Symmetry
from lerobot_juicer.envs.tasks.base import PartInfo, Randomness, register_task
from lerobot_juicer.envs.tasks.geometry import (
    add_box,
    add_cylinder,
    add_part_body,
    add_ring_socket,
    add_sphere,
)
from lerobot_juicer.envs.tasks.legged_table import beside_lying_leg, lying_leg
from lerobot_juicer.envs.tasks.one_leg import SOCKET_AT
from lerobot_juicer.envs.tasks.screw import Thread

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec

# FurnitureSim's lamp at about half scale (foot 85 mm square, cap Ø78 mm, bulb glass Ø60 mm there).
# The base: origin at the foot's centre; a square foot, a neck, and a cap that is a ring round the socket.
FOOT_HALF = (0.021, 0.021, 0.005)
NECK_RADIUS, NECK_HALF = 0.008, 0.008
CAP_RADIUS, CAP_HEIGHT = 0.0195, 0.012  # the socket is as deep as the cap is high; the neck is its floor
# The cap's 16 boxes: corners at CAP_RADIUS, flats at this radius (corners at 1.0216 × the flats' radius).
CAP_FLATS = CAP_RADIUS / 1.0216
CAP_FLOOR = FOOT_HALF[2] + 2 * NECK_HALF  # above the base's origin
CAP_TOP = CAP_FLOOR + CAP_HEIGHT
# The bulb: origin at the collar's centre, stud below, glass above.
STUD_RADIUS, STUD_LENGTH = 0.0045, CAP_HEIGHT
COLLAR_RADIUS, COLLAR_HALF = 0.0095, 0.003
BULB_NECK_RADIUS, BULB_NECK_HALF = 0.006, 0.002
GLASS_RADIUS = 0.0105
GLASS_AT = (
    COLLAR_HALF + 2 * BULB_NECK_HALF + GLASS_RADIUS - 0.002
)  # the sphere's centre, overlapping the neck
SEATED = 0.0005  # m the screwed stud's tip stays above the socket's floor
# The shade: origin at its wide rim's centre; inner radius from RIM_INNER at the rim to TOP_INNER at the top.
# Seated over the screwed bulb it leaves 4.7 mm round the glass and 4.4 mm above it (a bulb leaning in its
# socket's play still fits), and its rim 7.9 mm above the foot.
SHADE_HEIGHT, SHADE_WALL = 0.054, 0.0025
RIM_INNER, TOP_INNER = 0.023, 0.0125
SPOKE_HALF = 0.001  # the spider's spokes: three thin bars across the top opening
FINIAL_RADIUS, FINIAL_HALF = 0.006, 0.006
FINIAL = "finial"  # the geom's name: the experts hold the shade by it
# How far below the cap's top the shade's rim rests: where its inner faces narrow to the cap's edge. Both
# are polygons (12 and 16 sides), so with the relative turn the edge meets them between the cap's flats and
# its corners: the middle is taken, within 1 mm of either.
SHADE_REST = SHADE_HEIGHT * (RIM_INNER - (CAP_FLATS + CAP_RADIUS) / 2) / (RIM_INNER - TOP_INNER)
BRASS, GLASS, CLOTH = (0.75, 0.6, 0.3, 1), (0.95, 0.95, 0.8, 0.9), (0.9, 0.85, 0.7, 1)


@register_task("lamp", "Lamp")
class Lamp(AssemblyTask):
    episode_seconds = 70.0
    screw_seconds = 60.0
    parts = [
        PartInfo("bulb", "bulb", movable=True),
        PartInfo("shade", "shade", movable=True),
        PartInfo("base", "base", movable=True),
        PartInfo("fixture", "fixture", movable=False),
    ]
    assemblies = [
        Assembly("bulb", "base", (0.0, 0.0, CAP_TOP + SEATED + COLLAR_HALF), symmetry=Symmetry.AXIAL),
        Assembly("shade", "base", (0.0, 0.0, CAP_TOP - SHADE_REST), symmetry=Symmetry.ANY, after="bulb"),
    ]

    def thread_specs(self) -> list[Thread]:
        return [
            Thread(
                name="socket",
                male="bulb",
                female="base",
                mouth=(0.0, 0.0, CAP_TOP),
                axis=(0.0, 0.0, -1.0),
                tip=COLLAR_HALF + STUD_LENGTH,
                seat_depth=CAP_HEIGHT - SEATED,
                max_offset=max(self.clearance, 0.001),
            )
        ]

    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:
        socket_radius = STUD_RADIUS + self.clearance / 2

        base = add_part_body(spec.worldbody, "base", movable=True)
        add_box(base, FOOT_HALF, rgba=(0.25, 0.25, 0.3, 1), mass=0.04, name="base")
        add_cylinder(base, NECK_RADIUS, NECK_HALF, (0, 0, FOOT_HALF[2] + NECK_HALF), rgba=BRASS, mass=0.005)
        add_ring_socket(
            base,
            (0, 0, CAP_FLOOR),
            socket_radius,
            CAP_FLATS - socket_radius,
            CAP_HEIGHT,
            rgba=BRASS,
            segments=16,
            mass=0.0005,
        )

        bulb = add_part_body(spec.worldbody, "bulb", movable=True)
        add_cylinder(bulb, COLLAR_RADIUS, COLLAR_HALF, rgba=BRASS, mass=0.008, name="bulb")
        add_cylinder(
            bulb, STUD_RADIUS, STUD_LENGTH / 2, (0, 0, -COLLAR_HALF - STUD_LENGTH / 2), rgba=BRASS, mass=0.004
        )
        add_cylinder(
            bulb,
            BULB_NECK_RADIUS,
            BULB_NECK_HALF,
            (0, 0, COLLAR_HALF + BULB_NECK_HALF),
            rgba=GLASS,
            mass=0.002,
        )
        add_sphere(bulb, GLASS_RADIUS, (0, 0, GLASS_AT), rgba=GLASS, mass=0.006)

        shade = add_part_body(spec.worldbody, "shade", movable=True)
        add_ring_socket(
            shade,
            (0, 0, 0),
            RIM_INNER,
            SHADE_WALL,
            SHADE_HEIGHT,
            rgba=CLOTH,
            segments=12,
            mass=0.0006,
            top_inner_radius=TOP_INNER,
        )
        spoke_z = SHADE_HEIGHT + SPOKE_HALF  # on the rim's top, clear of the glass below
        for k in range(3):
            a = 2 * np.pi * k / 3
            add_box(
                shade,
                (TOP_INNER + SHADE_WALL / 2, 0.0015, SPOKE_HALF),
                (0, 0, spoke_z),
                quat=(np.cos(a / 2), 0, 0, np.sin(a / 2)),
                rgba=BRASS,
                mass=0.0003,
            )
        add_cylinder(
            shade,
            FINIAL_RADIUS,
            FINIAL_HALF,
            (0, 0, spoke_z + SPOKE_HALF + FINIAL_HALF),
            rgba=BRASS,
            mass=0.001,
            name=FINIAL,
        )

        # Apart until the first layout places them (see round_table).
        for k, body in enumerate((base, bulb, shade)):
            body.pos = [0.0, 0.0, 0.2 * (k + 1)]
        fixture = add_part_body(spec.worldbody, "fixture", movable=False)
        # FurnitureSim's fixture is a U open towards the arm: walls behind the foot and on both sides
        # (0.5 mm clear of it), so a twist of the bulb cannot turn the square foot.
        walls = (0.3, 0.3, 0.35, 1)
        side = FOOT_HALF[0] + 0.0055
        add_box(fixture, (side + 0.005, 0.005, 0.01), (0, FOOT_HALF[1] + 0.0055, 0.01), rgba=walls)
        for sign in (-1, 1):
            add_box(fixture, (0.005, FOOT_HALF[1] + 0.01, 0.01), (sign * side, 0, 0.01), rgba=walls)

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        c = np.array([*robot.workspace_center, 0.0])
        # The socket where one_leg's is (one_leg's tabletop centre + SOCKET_AT): within every arm's reach
        # with the hand pointing straight down, which a 5-DoF arm's twist needs.
        base_pos = c + [SOCKET_AT[0], 0.5 * robot.workspace_radius + SOCKET_AT[1], FOOT_HALF[2]]
        upright = np.array([1.0, 0, 0, 0])
        poses = {
            "base": (base_pos, upright),
            "fixture": (base_pos - [0, 0, FOOT_HALF[2]], upright),
        }
        # The bulb's extent from its origin along its axis, and its widest radius.
        reach = max(COLLAR_HALF + STUD_LENGTH, GLASS_AT + GLASS_RADIUS)
        front_edge = base_pos[1] - FOOT_HALF[1]
        # Lying on its side, just above its resting height (collar and glass both clear of the table); the
        # stud away from the base, as round_table's leg, so the SO arms stand it up with the wrist turn they have.
        pos, quat = lying_leg(
            robot, rng, randomness, c[0], front_edge, half_length=reach, radius=GLASS_RADIUS, turn=np.pi
        )
        poses["bulb"] = (pos + [0, 0, 0.0005], quat)
        poses["shade"] = beside_lying_leg(
            robot, rng, randomness, c[0], front_edge, reach, GLASS_RADIUS, RIM_INNER + SHADE_WALL, 0.0005
        )
        return poses
