"""`transport`: move the toy from the right bin into the left bin (ScalingUp's bin transport).

Two fixed totes made of ScalingUp's five collision boxes (floor, two flared y-walls, two flared
x-walls), also drawn as their visual, centred at x = 0.4 either side of the arm's axis at
|y| ~ U(0.22, 0.24), yawed U(-0.1, 0.1) rad. One procedural toy per episode (`toys.py`: 22 training
shapes, 8 held-out ones; task option `toy_split`), dropped with a rotation uniform on SO(3) from
0.15-0.25 m above the table over the right bin; a layout is kept once the toy rests on (or in) the
right bin and is at rest. Success: `check_inside(toy, left bin)`. The toy is picked once per episode: layouts drawn
again for the same episode drop the same toy. Changed from ScalingUp: the model is not rebuilt per
episode (the toy bank switches toys on one body, see `toys.ToyBank`); the toys' smallest extent is
capped (see `toys.MAX_SMALLEST_EXTENT`); the front-camera visibility check on reset is left out.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.state_api import check_inside, check_on_top_of
from lerobot_juicer.envs.tasks.base import PART_PREFIX, PartInfo, Randomness, register_task, yaw_quat
from lerobot_juicer.envs.tasks.tabletop.base import TabletopTask, source_point
from lerobot_juicer.envs.tasks.tabletop.objects import add_object, add_primitive
from lerobot_juicer.envs.tasks.tabletop.toys import ToyBank
from lerobot_juicer.transforms import euler_quat, random_quat

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.robots import RobotSpec
    from lerobot_juicer.envs.state_api import EnvState

# The tote's collision boxes: (half-size, position, roll about x, pitch about y) in the tote's frame.
TOTE_BOXES = (
    ((0.14, 0.2, 0.02), (0.0, 0.0, -0.0165), 0.0, 0.0),  # floor
    ((0.14, 0.015, 0.06), (0.0, 0.20, 0.06), -0.1, 0.0),  # y-walls, flared outward
    ((0.14, 0.015, 0.06), (0.0, -0.20, 0.06), 0.1, 0.0),
    ((0.014, 0.2, 0.06), (0.15, 0.0, 0.06), 0.0, 0.15),  # x-walls, flared outward
    ((0.014, 0.2, 0.06), (-0.15, 0.0, 0.06), 0.0, -0.15),
)
TOTE_X = 0.4
TOTE_Z = 0.05
TOTE_Y = (0.22, 0.24)  # |y| of each tote's centre
TOTE_YAW = 0.1  # rad, either way
TOY_SPREAD = 0.1  # m, planar offset of the drop point from the right tote's centre, either way
TOY_DROP_Z = (0.2, 0.3)
AT_REST = 1e-3  # m/s and rad/s: a toy still moving after the settle gets a new drop
ON_BIN_THRESHOLD = 0.5  # mean contact normal · z of a toy resting on the tote (its floor or a flared wall)


def build_tote(spec: mujoco.MjSpec, name: str, scale: float) -> None:
    root = add_object(spec, name, free=False)
    for half, pos, roll, pitch in TOTE_BOXES:
        add_primitive(
            root, "box", half, scale, pos=pos, quat=euler_quat(roll, pitch, 0.0), rgba=(0.2, 0.35, 0.6, 1)
        )


@register_task("transport", "TabletopTransport")
class Transport(TabletopTask):
    domain = "transport"
    instruction = "move the toy into the left bin"
    episode_seconds = 100.0
    settle_seconds = 1.5
    options = ("toy_split",)
    parts = [
        PartInfo("toy", "toy", movable=True),
        PartInfo("left_bin", "bin", movable=False),
        PartInfo("right_bin", "bin", movable=False),
    ]

    def __init__(self, toy_split: str = "train", **options):
        super().__init__(**options)
        self.toy_split = toy_split
        self.bank = ToyBank(toy_split)  # raises on an unknown split, listing the splits
        self.toy = 0
        self._episode_toy: int | None = None

    @property
    def toy_name(self) -> str:
        return self.bank.toys[self.toy].name

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        for name in ("left_bin", "right_bin"):
            build_tote(spec, name, scale)
        self.bank.build(add_object(spec, "toy", free=True), scale)

    def bind(self, model: mujoco.MjModel) -> None:
        self.bank.bind(model, PART_PREFIX + "toy")
        self.bank.select(self.toy)

    def _select(self, index: int) -> None:
        self.toy = index
        self.bank.select(index)

    def reset(self) -> None:
        self._episode_toy = None

    def initial_poses(self, robot: RobotSpec, rng: np.random.Generator, randomness: Randomness):
        if self._episode_toy is None:
            self._episode_toy = int(rng.integers(len(self.bank)))
        self._select(self._episode_toy)
        s = self.scale
        poses = {}
        for name, sign in (("left_bin", 1.0), ("right_bin", -1.0)):
            y = sign * rng.uniform(*TOTE_Y)
            poses[name] = (source_point((TOTE_X, y, TOTE_Z), s), yaw_quat(rng.uniform(-TOTE_YAW, TOTE_YAW)))
        right = poses["right_bin"][0] / s
        drop = (
            TOTE_X + rng.uniform(-TOY_SPREAD, TOY_SPREAD),
            right[1] + rng.uniform(-TOY_SPREAD, TOY_SPREAD),
            rng.uniform(*TOY_DROP_Z),
        )
        poses["toy"] = (source_point(drop, s), random_quat(rng))
        return poses

    def layout_ok(self, env: JuicerEnv) -> bool:
        """The toy lies still on (or in) the right bin: not still rolling, rocking or bouncing."""
        if np.abs(env.data.joint(PART_PREFIX + "toy").qvel).max() > AT_REST:
            return False
        state = env.state()
        return check_on_top_of(state, "toy", "right bin", threshold=ON_BIN_THRESHOLD) or check_inside(
            state, "toy", "right bin"
        )

    def describe(self, env: JuicerEnv) -> dict:
        return {"toy": self.toy_name, "toy_split": self.toy_split}

    # ------------------------------------------------------------- task-side state
    def extra_state(self) -> np.ndarray:
        return np.array([float(self.toy)])

    def set_extra_state(self, values: np.ndarray) -> None:
        if values.shape != (1,):
            raise ValueError(f"task {self.name!r} keeps 1 extra value (the toy index), got {values.size}")
        self._select(int(values[0]))

    def conditions(self, state: EnvState) -> list[bool]:
        return [check_inside(state, "toy", "left bin")]
