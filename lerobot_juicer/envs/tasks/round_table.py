"""`round_table`: FurnitureBench's round table in primitives scaled to small arms — a round tabletop
lying upside down in its fixture with a hub at its centre, a leg whose stud goes into the hub, and a
base whose stud goes into the socket in the leg's other end.

The leg lies on the table as `one_leg`'s does, stud end away from the tabletop; it has a top and a bottom
(stud below, socket above), so it counts as inserted only stud first. The base stands on its stud, as
FurnitureSim spawns it, with a knob on top where the jaws take it, so it is inserted as it is picked. The
base stands as far from the arm's base as the leg lies, beside it on the side away from the tabletop. With `screw=True` each stud has its
thread: the leg into the hub, then the base into the leg (FurnitureSim: 1.8 and 1.65 turns).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.assembly import Assembly, AssemblyTask, Symmetry
from lerobot_juicer.envs.tasks.base import PartInfo, Randomness, register_task
from lerobot_juicer.envs.tasks.geometry import add_box, add_cylinder, add_part_body, add_ring_socket
from lerobot_juicer.envs.tasks.legged_table import WOOD, beside_lying_leg, lying_leg
from lerobot_juicer.envs.tasks.one_leg import SOCKET_AT
from lerobot_juicer.envs.tasks.screw import Thread

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec

# FurnitureSim's round table at about half scale (top Ø200 mm, leg Ø42.5 mm, base Ø130 mm there).
TOP_RADIUS, TOP_HALF_Z = 0.05, 0.006
HUB_HEIGHT, HUB_WALL = 0.02, 0.004  # the leg's stud as long: 12 mm of it in the hub at release
STUD_RADIUS = 0.0045  # both studs, the leg's and the base's
LEG_RADIUS, LEG_HALF = 0.008, 0.03  # the leg's body (one_leg's radius); its stud adds HUB_HEIGHT below
SOCKET_DEPTH = 0.012  # the blind socket in the leg's top end
BASE_RADIUS, BASE_HALF_Z = 0.028, 0.004
BASE_STUD = SOCKET_DEPTH  # length of the base's stud
KNOB_RADIUS, KNOB_HALF = 0.007, 0.01  # the grip on the base's upper face
SEATED = 0.0005  # m a screwed stud's tip stays above its hole's floor


@register_task("round_table", "RoundTable")
class RoundTable(AssemblyTask):
    episode_seconds = 80.0
    screw_seconds = 60.0
    parts = [
        PartInfo("leg", "leg", movable=True),
        PartInfo("base", "base", movable=True),
        PartInfo("tabletop", "tabletop", movable=True),
        PartInfo("fixture", "fixture", movable=False),
    ]
    assemblies = [
        Assembly("leg", "tabletop", (0.0, 0.0, TOP_HALF_Z + HUB_HEIGHT + LEG_HALF), symmetry=Symmetry.AXIAL),
        Assembly("base", "leg", (0.0, 0.0, LEG_HALF + BASE_HALF_Z), symmetry=Symmetry.AXIAL),
    ]

    def thread_specs(self) -> list[Thread]:
        offset = max(self.clearance, 0.001)
        return [
            Thread(
                name="hub",
                male="leg",
                female="tabletop",
                mouth=(0.0, 0.0, TOP_HALF_Z + HUB_HEIGHT),
                axis=(0.0, 0.0, -1.0),
                tip=LEG_HALF + HUB_HEIGHT,
                seat_depth=HUB_HEIGHT - SEATED,
                max_offset=offset,
            ),
            Thread(
                name="leg_socket",
                male="base",
                female="leg",
                mouth=(0.0, 0.0, LEG_HALF),
                axis=(0.0, 0.0, -1.0),
                tip=BASE_HALF_Z + BASE_STUD,
                seat_depth=SOCKET_DEPTH - SEATED,
                max_offset=offset,
            ),
        ]

    def build(self, spec: mujoco.MjSpec, robot: RobotSpec) -> None:

        socket_radius = STUD_RADIUS + self.clearance / 2
        dark = (0.4, 0.3, 0.25, 1)

        top = add_part_body(spec.worldbody, "tabletop", movable=True)
        add_cylinder(top, TOP_RADIUS, TOP_HALF_Z, rgba=(0.85, 0.72, 0.55, 1), mass=0.12, name="tabletop")
        add_ring_socket(top, (0, 0, TOP_HALF_Z), socket_radius, HUB_WALL, HUB_HEIGHT, rgba=dark, mass=0.002)

        leg = add_part_body(spec.worldbody, "leg", movable=True)
        solid_half = LEG_HALF - SOCKET_DEPTH / 2
        add_cylinder(leg, LEG_RADIUS, solid_half, (0, 0, -SOCKET_DEPTH / 2), rgba=WOOD, mass=0.02, name="leg")
        # The socket's wall no wider than the leg: its boxes' corners (1.0216 × the flats' radius with 16
        # segments) stay inside the leg's radius, so the lying leg rests on its body and the jaws close
        # on the same width anywhere along it.
        add_ring_socket(
            leg,
            (0, 0, LEG_HALF - SOCKET_DEPTH),
            socket_radius,
            LEG_RADIUS / 1.0216 - socket_radius,
            SOCKET_DEPTH,
            rgba=WOOD,
            segments=16,
            mass=0.0005,
        )
        add_cylinder(
            leg, STUD_RADIUS, HUB_HEIGHT / 2, (0, 0, -LEG_HALF - HUB_HEIGHT / 2), rgba=dark, mass=0.002
        )

        base = add_part_body(spec.worldbody, "base", movable=True)
        add_cylinder(base, BASE_RADIUS, BASE_HALF_Z, rgba=(0.7, 0.55, 0.4, 1), mass=0.03, name="base")
        add_cylinder(
            base, STUD_RADIUS, BASE_STUD / 2, (0, 0, -BASE_HALF_Z - BASE_STUD / 2), rgba=dark, mass=0.002
        )
        add_cylinder(base, KNOB_RADIUS, KNOB_HALF, (0, 0, BASE_HALF_Z + KNOB_HALF), rgba=dark, mass=0.004)

        # Apart until the first layout places them: a model's first step has every part at its body's
        # position, and three parts overlapping there fill the constraint arena with their contacts.
        for k, body in enumerate((top, leg, base)):
            body.pos = [0.0, 0.0, 0.2 * (k + 1)]
        fixture = add_part_body(spec.worldbody, "fixture", movable=False)
        # Two low walls tangent to the tabletop behind it and beside it (the fixture body sits at its centre).
        add_box(fixture, (TOP_RADIUS, 0.005, 0.01), (0, TOP_RADIUS + 0.006, 0.01), rgba=(0.3, 0.3, 0.35, 1))
        add_box(fixture, (0.005, TOP_RADIUS, 0.01), (-TOP_RADIUS - 0.006, 0, 0.01), rgba=(0.3, 0.3, 0.35, 1))

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        c = np.array([*robot.workspace_center, 0.0])
        # The hub where one_leg's socket is (one_leg's tabletop centre + SOCKET_AT).
        top_pos = c + [SOCKET_AT[0], 0.5 * robot.workspace_radius + SOCKET_AT[1], TOP_HALF_Z]
        upright = np.array([1.0, 0, 0, 0])
        poses = {
            "tabletop": (top_pos, upright),
            "fixture": (top_pos - [0, 0, TOP_HALF_Z], upright),
        }
        reach = LEG_HALF + HUB_HEIGHT  # the leg's extent from its origin, stud end
        front_edge = top_pos[1] - TOP_RADIUS
        # Stud end away from the tabletop: the SO arms stand it up stud down with the wrist turn they have
        # (the other way round, SO-101 found no plan on seeds 0-3).
        poses["leg"] = lying_leg(
            robot, rng, randomness, c[0], front_edge, half_length=reach, radius=LEG_RADIUS, turn=np.pi
        )
        poses["base"] = beside_lying_leg(
            robot, rng, randomness, c[0], front_edge, reach, LEG_RADIUS, BASE_RADIUS, BASE_STUD + BASE_HALF_Z
        )
        return poses
