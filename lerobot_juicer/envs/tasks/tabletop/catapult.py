"""`catapult_<box>`: put the yellow block on the catapult arm, press the button, hit the named box.

ScalingUp's catapult, already made of primitives: a fixed base with two rails, a button on a slide
(0..0.01 m, sprung up) and an arm on a hinge (0..1 rad) whose spring pulls it up; an equality weld,
`part/catapult/trigger`, holds the arm down from reset on. Pressing the button past 80 % of its travel
while the weld is active switches the weld off (`data.eq_active`, part of MuJoCo's integration state)
and the arm throws whatever lies on it toward -y, where the three fixed target boxes stand; where the
block sits along the arm sets how far it flies. The episode ends 4 s after the shot (unless the block
already is in the box), or as soon as the robot carries a grasped object past y = 0 (ScalingUp's rule
against carrying the block into a box). Success: `check_inside(yellow block, <box>)`. The arms' home
poses hold the hand over the block's flight path: a policy moves it aside (to the button) before the
shot.

Springs and dampers follow Froude scaling (stiffness × s⁴, damping × s⁴·⁵ for the hinge; × s² and
× s²·⁵ for the button), so a throw is the same parabola in layout units on every arm. Changed from
ScalingUp: the arm's mass, spring and damping are our own, the spring's rest angle beyond the stop so
that the block leaves at the stop (with ScalingUp's values the furthest box is out of range); the
button is preloaded against gravity; the catapult stands on the table (ScalingUp's floats 1 cm above
it) and the block starts on the table (ScalingUp's starts below the table top).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lerobot_juicer.envs.state_api import check_inside
from lerobot_juicer.envs.tasks.base import PART_PREFIX, PartInfo, Randomness, register_task
from lerobot_juicer.envs.tasks.tabletop.base import TabletopTask, source_point
from lerobot_juicer.envs.tasks.tabletop.objects import (
    SLIPPERY_FRICTION,
    add_hinge,
    add_link,
    add_object,
    add_primitive,
    add_slide,
)

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.robots import RobotSpec
    from lerobot_juicer.envs.state_api import EnvState

CATAPULT_AT = (0.5, 0.2, 0.065)  # base on the table top (z = 0.05 in ScalingUp's frame)
BASE_BOXES = (  # (half-size, position) in the catapult's frame
    ((0.03, 0.03, 0.015), (-0.2, 0.225, 0.0)),  # button housing
    ((0.015, 0.15, 0.015), (0.045, 0.105, 0.0)),  # rails either side of the arm
    ((0.015, 0.15, 0.015), (-0.045, 0.105, 0.0)),
    ((0.03, 0.015, 0.015), (0.0, -0.03, 0.0)),  # cross-bar
)
BUTTON_AT = (-0.2, 0.225, 0.015)
BUTTON_TRAVEL = 0.01
BUTTON_MASS = 0.01
BUTTON_STIFFNESS = 50.0  # N/m at scale 1
BUTTON_SPRINGREF = -0.003  # preloaded: the button rests at the top of its travel against gravity
BUTTON_DAMPING = 1.0
ARM_HALF = (0.03, 0.15, 0.015)
ARM_MASS = 0.05
ARM_LIMIT = 1.0  # rad
ARM_STIFFNESS = 0.45  # N·m/rad at scale 1
ARM_SPRINGREF = 1.5  # rad, beyond the stop: the arm is still driven when it hits it, which throws
ARM_DAMPING = 0.005
# The button counts as pressed past this share of its travel (the state API's "activated").
PRESSED_SHARE = 0.8
END_AFTER_SHOT = 4.0  # s
BLOCK_HALF = 0.02
BLOCK_MASS = 0.05
BLOCK_AT = (0.3, 0.35)
BLOCK_SPREAD = {Randomness.LOW: 0.0, Randomness.MED: 0.03, Randomness.HIGH: 0.05}
BOXES = {"closest": -0.1, "middle": -0.3, "furthest": -0.5}  # y of each target box at x = 0.5
BOX_X = 0.5
BOX_BASE = ((0.08, 0.08, 0.02), (0.0, 0.0, 0.0))
BOX_WALLS = (
    ((0.08, 0.01, 0.06), (0.0, 0.07, 0.06)),
    ((0.08, 0.01, 0.06), (0.0, -0.07, 0.06)),
    ((0.01, 0.08, 0.06), (0.07, 0.0, 0.06)),
    ((0.01, 0.08, 0.06), (-0.07, 0.0, 0.06)),
)
BOX_CENTER_Z = 0.07
TRIGGER = "catapult/trigger"
# A stiff weld: MuJoCo's default softness lets the sprung arm lift off its rest noticeably at small scales.
LATCH_SOLREF = (0.004, 1.0)
LATCH_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
NOT_FIRED = -1.0


def build_catapult(spec: mujoco.MjSpec, scale: float) -> None:
    """The catapult at the origin of its mocap root (placed by `initial_poses`), latched."""
    import mujoco

    s = scale
    root = add_object(spec, "catapult", free=False)
    for half, pos in BASE_BOXES:
        add_primitive(root, "box", half, s, pos=pos, rgba=(0.45, 0.3, 0.2, 1))
    button = add_link(root, "catapult", "button", pos=[s * v for v in BUTTON_AT])
    add_slide(
        button,
        "catapult/button_slider",
        (0, 0, -1),
        (0.0, s * BUTTON_TRAVEL),
        stiffness=BUTTON_STIFFNESS * s**2,
        springref=s * BUTTON_SPRINGREF,
        damping=BUTTON_DAMPING * s**2.5,
    )
    add_primitive(button, "capsule", (0.015, 0.006), s, mass=BUTTON_MASS, rgba=(0.85, 0.1, 0.1, 1))
    add_primitive(button, "cylinder", (0.015, 0.02), s, rgba=(0.85, 0.1, 0.1, 1), collides=False)
    arm = add_link(root, "catapult", "catapult_arm")
    add_hinge(
        arm,
        "catapult/catapult_hinge",
        (1, 0, 0),
        (0.0, ARM_LIMIT),
        stiffness=ARM_STIFFNESS * s**4,
        springref=ARM_SPRINGREF,
        damping=ARM_DAMPING * s**4.5,
    )
    add_primitive(arm, "box", ARM_HALF, s, pos=(0, ARM_HALF[1], 0), mass=ARM_MASS, rgba=(0.6, 0.45, 0.3, 1))
    for link in ("button", "catapult_arm"):
        spec.add_exclude(bodyname1=PART_PREFIX + "catapult", bodyname2=f"{PART_PREFIX}catapult/{link}")
    # The latched arm lies flush on the table top; they touch only once it has fired.
    spec.add_exclude(bodyname1=PART_PREFIX + "catapult/catapult_arm", bodyname2=PART_PREFIX + "table")
    weld = spec.add_equality(
        name=PART_PREFIX + TRIGGER,
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1=PART_PREFIX + "catapult/catapult_arm",
        name2=PART_PREFIX + "catapult",
    )
    weld.active = True
    weld.data = np.zeros(len(weld.data))  # relpose zero: welded at the hinge's zero (the arm down)
    weld.data[10] = 1.0  # torquescale
    weld.solref = list(LATCH_SOLREF)
    weld.solimp = list(LATCH_SOLIMP)


def build_target_box(spec: mujoco.MjSpec, name: str, scale: float) -> None:
    root = add_object(spec, name, free=False)
    for half, pos in (BOX_BASE, *BOX_WALLS):
        geom = add_primitive(
            root, "box", half, scale, pos=pos, rgba=(0.3, 0.45, 0.7, 1), friction=SLIPPERY_FRICTION
        )
        geom.condim = 1
        geom.priority = 2


class Catapult(TabletopTask):
    """One of the three catapult tasks; subclasses set `target` (closest / middle / furthest)."""

    domain = "catapult"
    target: ClassVar[str]
    episode_seconds = 60.0
    settle_seconds = 0.5
    has_dynamics = True
    parts = [
        PartInfo("yellow_block", "block", movable=True),
        PartInfo(
            "catapult",
            "catapult",
            movable=False,
            joints=["catapult/button_slider", "catapult/catapult_hinge"],
        ),
        *(PartInfo(f"{box}_box", "box", movable=False) for box in BOXES),
    ]

    def __init__(self, **options):
        super().__init__(**options)
        self.fired_at = NOT_FIRED

    def bind(self, model: mujoco.MjModel) -> None:
        button = model.joint(PART_PREFIX + "catapult/button_slider")
        self._trigger = model.equality(PART_PREFIX + TRIGGER).id
        self._button = int(button.qposadr[0])
        self._pressed = PRESSED_SHARE * float(button.range[1])

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        build_catapult(spec, scale)
        for box in BOXES:
            build_target_box(spec, f"{box}_box", scale)
        block = add_object(spec, "yellow_block", free=True)
        add_primitive(block, "box", [BLOCK_HALF] * 3, scale, mass=BLOCK_MASS, rgba=(0.95, 0.85, 0.1, 1))

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        s, up = self.scale, np.array([1.0, 0, 0, 0])
        spread = BLOCK_SPREAD[Randomness(randomness)]
        # Toward -y only: the button housing stands just beyond the block's start in +y.
        offset = (rng.uniform(-spread, spread), rng.uniform(-spread, 0.0), 0.0)
        block = np.array([*BLOCK_AT, 0.05 + BLOCK_HALF]) + offset
        poses = {
            "catapult": (source_point(CATAPULT_AT, s), up),
            "yellow_block": (source_point(block, s), up),
        }
        for box, y in BOXES.items():
            poses[f"{box}_box"] = (source_point((BOX_X, y, BOX_CENTER_Z), s), up)
        return poses

    # ------------------------------------------------------------- mechanism
    def reset(self) -> None:
        self.fired_at = NOT_FIRED

    def after_substep(self, env: JuicerEnv) -> None:
        if env.data.eq_active[self._trigger] and env.data.qpos[self._button] > self._pressed:
            env.data.eq_active[self._trigger] = 0
            self.fired_at = float(env.data.time)

    def extra_state(self) -> np.ndarray:
        return np.array([self.fired_at])

    def set_extra_state(self, values: np.ndarray) -> None:
        if values.shape != (1,):
            raise ValueError(f"task {self.name!r} keeps 1 extra value (the shot time), got {values.size}")
        self.fired_at = float(values[0])

    # ------------------------------------------------------------- judging
    def conditions(self, state: EnvState) -> list[bool]:
        return [check_inside(state, "yellow block", f"{self.target} box")]

    def failure(self, env: JuicerEnv) -> str | None:
        dropped = super().failure(env)
        if dropped is not None:
            return dropped
        shot_over = self.fired_at != NOT_FIRED and env.data.time - self.fired_at >= END_AFTER_SHOT
        if shot_over and not all(self.conditions(env.state())):
            return (
                f"the catapult fired {END_AFTER_SHOT:g} s ago and the block is not in the {self.target} box"
            )
        if env.ee_pose()[1] < 0.0 and env.state().grasped:
            return "the robot carried a grasped object toward the boxes (y < 0)"
        return None


for _target in BOXES:
    register_task(f"catapult_{_target}", f"TabletopCatapult{_target.capitalize()}")(
        type(
            f"Catapult{_target.capitalize()}",
            (Catapult,),
            {
                "target": _target,
                "instruction": "move the block onto the catapult arm, then press the button to shoot the block "
                f"into the {_target} box",
                "__module__": __name__,
            },
        )
    )
