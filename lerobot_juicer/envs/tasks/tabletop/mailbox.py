"""`mailbox`: open the wall mailbox, put the package in, raise the flag, close the lid (ScalingUp's mailbox).

The instruction is ScalingUp's config string; its paper's example completion says "send the amazon
package for return". The mailbox is fixed (yaw 3.14, as ScalingUp's `euler="0 0 3.14"`) and built
from its collision boxes: frictionless shell walls, a slab lid on a hinge along the top back edge
(0..2 rad, weak spring toward open), a handle rigidly fixed to the lid, and a flag on a hinge outside
the shell's +x wall (0..1.65 rad). Both start shut: the lid, its handle and the flag's plate weigh
more than their springs pull. Hinge damping, stiffness and armature scale with the layout
(`scaled_dynamics`) so that the low-cost arms move a lid that asks them for the same share of its
weight. The package is ScalingUp's two collision boxes: an upright slab 0.20 × 0.13 × 0.052 m,
bottom-heavy (0.02 + 0.12 kg), dropped at its start point with the identity rotation. Contact
priorities are ScalingUp's: the handle's and flag's friction wins over the fingers', the package's over
the frictionless shell. Success: the
lid closed, the package inside the shell's box, the flag raised. Every randomness level draws
ScalingUp's start range.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.state_api import check_activated, check_deactivated, check_inside
from lerobot_juicer.envs.tasks.base import PART_PREFIX, PartInfo, Randomness, register_task, yaw_quat
from lerobot_juicer.envs.tasks.tabletop.base import TabletopTask, source_point
from lerobot_juicer.envs.tasks.tabletop.objects import (
    add_hinge,
    add_link,
    add_object,
    add_primitive,
    axis_quat,
    scaled_dynamics,
)

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.robots import RobotSpec
    from lerobot_juicer.envs.state_api import EnvState

MAILBOX_AT = (0.4, -0.1, 0.06)
MAILBOX_YAW = 3.14
# Shell collision boxes in the mailbox frame: (half-size, position, tilt about x).
SHELL = [
    ((0.13, 0.07, 0.008), (0.0, 0.0, -0.008), 0.0),  # floor
    ((0.13, 0.008, 0.13), (0.0, 0.07, 0.12), 0.0),  # back wall
    ((0.13, 0.008, 0.108), (0.0, -0.07, 0.108), 0.0),  # front wall
    ((0.008, 0.07, 0.10), (0.12, 0.0, 0.10), 0.0),  # side walls
    ((0.008, 0.07, 0.10), (-0.12, 0.0, 0.10), 0.0),
    ((0.008, 0.07, 0.03), (0.12, 0.0, 0.20), 0.3),  # side wedges under the sloped lid
    ((0.008, 0.07, 0.03), (-0.12, 0.0, 0.20), 0.3),
]
FRICTIONLESS = (0.0, 0.0, 0.0)

LID_AT = (0.0, 0.066561, 0.255833)  # the hinge line, top back edge
LID_BOX = ((0.1218, 0.0698, 0.0065), (0.0, -0.0666, -0.0209), 0.304)  # in the lid frame, tilt about x
LID_MASS = 0.002  # ScalingUp's lid mesh: 0.001 kg visual + 0.001 kg collision
LID_HINGE = {"damping": 5.0, "armature": 0.008, "stiffness": 0.003, "springref": 2.0}
LID_RANGE = (0.0, 2.0)
# The handle's body frame is the mailbox frame (ScalingUp's offset cancels the lid's).
HANDLE_CYLINDER = ((0.01, 0.042), (0.0, -0.06, 0.25))  # radius, half-length (along x); position
HANDLE_MASS = 0.026  # the cylinder at MuJoCo's default density, as ScalingUp's model has it

FLAG_AT = (0.14, -0.054504, 0.205545)
FLAG_HINGE = {"damping": 2.0, "stiffness": 0.01, "springref": 1.65}
FLAG_RANGE = (0.0, 1.65)
# (half-size, position, mass): the massless arm and the plate (default density) that holds it down.
FLAG_BOXES = [
    ((0.01, 0.06, 0.0075), (0.005, 0.05, 0.0), 0.0),
    ((0.01, 0.016, 0.023), (0.005, 0.103, -0.015), 0.029),
]

# Package boxes in its body frame, both turned by ScalingUp's euler (1.57, 0.4, 1.57): (half-size,
# position, mass); the second is the ballast that makes it bottom-heavy.
PACKAGE_EULER = (1.57, 0.4, 1.57)
PACKAGE_BOXES = [
    ((0.08, 0.065, 0.026), (0.0, 0.003, 0.02), 0.02),
    ((0.02, 0.065, 0.026), (0.0, 0.003, -0.08), 0.12),
]
PACKAGE_X = (0.4, 0.5)
PACKAGE_Y = (0.3, 0.4)
PACKAGE_Z = 0.2

GRASPABLE_PRIORITY = 2  # handle and flag: their friction wins over the fingers' (ScalingUp's class)
PACKAGE_PRIORITY = 1  # the package's friction wins over the frictionless shell
SHELL_RGBA = (0.18, 0.2, 0.24, 1.0)


def _box(body, size, pos, tilt: float, scale, **kw) -> mujoco.MjsGeom:
    return add_primitive(body, "box", size, scale, pos=pos, quat=axis_quat((1, 0, 0), tilt), **kw)


def _frictionless(geom: mujoco.MjsGeom) -> None:
    geom.friction = list(FRICTIONLESS)
    geom.condim = 1


def _add_lid(mailbox: mujoco.MjsBody, scale: float) -> None:
    lid = add_link(mailbox, "mailbox", "mailbox_lid", pos=scale * np.asarray(LID_AT))
    dynamics = scaled_dynamics("hinge", scale, **LID_HINGE)
    add_hinge(lid, "mailbox/mailbox_lid_hinge", (-1, 0, 0), LID_RANGE, **dynamics)
    _frictionless(_box(lid, *LID_BOX, scale, mass=LID_MASS, rgba=SHELL_RGBA))
    handle = add_link(lid, "mailbox", "mailbox_lid_handle", pos=-scale * np.asarray(LID_AT))
    size, pos = HANDLE_CYLINDER
    along_x = axis_quat((0, 1, 0), np.pi / 2)
    rod = add_primitive(handle, "cylinder", size, scale, pos=pos, quat=along_x, mass=HANDLE_MASS)
    rod.rgba = [0.75, 0.75, 0.78, 1.0]
    rod.priority = GRASPABLE_PRIORITY


def _add_flag(mailbox: mujoco.MjsBody, scale: float) -> None:
    flag = add_link(mailbox, "mailbox", "mailbox_flag", pos=scale * np.asarray(FLAG_AT))
    add_hinge(
        flag, "mailbox/flag_hinge", (1, 0, 0), FLAG_RANGE, **scaled_dynamics("hinge", scale, **FLAG_HINGE)
    )
    for size, pos, mass in FLAG_BOXES:
        box = _box(flag, size, pos, 0.0, scale, mass=mass, rgba=(0.85, 0.1, 0.1, 1))
        box.priority = GRASPABLE_PRIORITY


@register_task("mailbox", "TabletopMailbox")
class Mailbox(TabletopTask):
    domain = "mailbox"
    instruction = "send the package for return"
    episode_seconds = 200.0
    settle_seconds = 1.0
    parts = [
        PartInfo(
            "mailbox", "mailbox", movable=False, joints=["mailbox/mailbox_lid_hinge", "mailbox/flag_hinge"]
        ),
        PartInfo("amazon_package", "package", movable=True),
    ]

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        mailbox = add_object(spec, "mailbox", free=False)
        for size, pos, tilt in SHELL:
            _frictionless(_box(mailbox, size, pos, tilt, scale, rgba=SHELL_RGBA))
        _add_lid(mailbox, scale)  # first: the mailbox's own name resolves to its first jointed link
        _add_flag(mailbox, scale)
        lid, flag = PART_PREFIX + "mailbox/mailbox_lid", PART_PREFIX + "mailbox/mailbox_flag"
        for a, b in ((PART_PREFIX + "mailbox", lid), (PART_PREFIX + "mailbox", flag), (flag, lid)):
            spec.add_exclude(bodyname1=a, bodyname2=b)
        from lerobot_juicer.transforms import euler_quat

        package = add_object(spec, "amazon_package", free=True)
        turn = tuple(euler_quat(*PACKAGE_EULER))
        for size, pos, mass in PACKAGE_BOXES:
            box = add_primitive(
                package, "box", size, scale, pos=pos, quat=turn, mass=mass, rgba=(0.72, 0.54, 0.33, 1)
            )
            box.priority = PACKAGE_PRIORITY

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        s = self.scale
        start = (rng.uniform(*PACKAGE_X), rng.uniform(*PACKAGE_Y), PACKAGE_Z)
        return {
            "mailbox": (source_point(MAILBOX_AT, s), yaw_quat(MAILBOX_YAW)),
            "amazon_package": (source_point(start, s), np.array([1.0, 0.0, 0.0, 0.0])),
        }

    def conditions(self, state: EnvState) -> list[bool]:
        return [
            check_deactivated(state, "mailbox"),  # the mailbox's joint is its lid hinge: the lid is shut
            check_inside(state, "amazon package", "mailbox"),
            check_activated(state, "mailbox flag"),
        ]
