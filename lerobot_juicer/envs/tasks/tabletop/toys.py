"""Procedural toys for `transport`: ScalingUp's 22 training and 8 held-out toys as unions of primitives.

Each toy is 2-6 boxes, capsules and ellipsoids whose union's bounding box has the extents of the GSO
toy it stands in for (`TRAIN_TOYS`, `TEST_TOYS`, ScalingUp metres), drawn from a generator seeded by
the toy's name (CRC-32), so a toy is the same on every machine. A torso spans the longest axis and
touches the bottom face, a cross piece spans the second axis and touches the top face; further pieces
hang off earlier ones inside the box.

`ToyBank` puts every toy of a split on one free body and switches one on per episode by editing model
fields: the other toys' geoms neither collide nor render, their boxes collapse to the body origin (the
state API boxes every geom of a body), and the body's inertial fields become the chosen toy's, taken
from a model compiled with that toy alone.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.tabletop.objects import add_primitive

if TYPE_CHECKING:
    import mujoco

# Extents (x, y, z) in metres of the GSO meshes the toys stand in for.
TRAIN_TOYS: dict[str, tuple[float, float, float]] = {
    "triceratops toy": (0.165, 0.063, 0.084),
    "t-rex toy": (0.217, 0.051, 0.095),
    "porter the tank engine toy": (0.037, 0.088, 0.050),
    "transformer bumblebee toy": (0.096, 0.038, 0.133),
    "dragon toy": (0.059, 0.201, 0.100),
    "rahzar action figure": (0.071, 0.082, 0.139),
    "horse toy": (0.185, 0.046, 0.123),
    "panda android toy": (0.061, 0.046, 0.076),
    "airhogs plane toy": (0.201, 0.204, 0.038),
    "orange android toy": (0.066, 0.046, 0.081),
    "lego android toy": (0.048, 0.044, 0.053),
    "turboprop airplane toy": (0.091, 0.091, 0.064),
    "therizinosaurus toy": (0.086, 0.163, 0.148),
    "unicorn action figure": (0.055, 0.148, 0.102),
    "bald eagle toy": (0.076, 0.071, 0.090),
    "lion action figure": (0.115, 0.042, 0.070),
    "raccoon plushie": (0.075, 0.156, 0.105),
    "squirrel plushie": (0.098, 0.139, 0.131),
    "kong dog toy": (0.045, 0.044, 0.072),
    "spiderman action figure": (0.047, 0.037, 0.144),
    "mario action figure": (0.063, 0.054, 0.102),
    "raphael toy": (0.097, 0.065, 0.130),
}
TEST_TOYS: dict[str, tuple[float, float, float]] = {
    "styracosaurus toy": (0.103, 0.044, 0.070),
    "chrome android toy": (0.069, 0.046, 0.081),
    "stomp and chomp grimlock action figure": (0.073, 0.143, 0.097),
    "bunny racer toy": (0.092, 0.088, 0.112),
    "sonny school bus toy": (0.065, 0.096, 0.092),
    "spinosaurus action figure": (0.058, 0.198, 0.100),
    "rhino toy": (0.041, 0.138, 0.060),
    "yoshi action figure": (0.069, 0.065, 0.113),
}
SPLITS = {"train": TRAIN_TOYS, "test": TEST_TOYS}
# The smallest extent is capped here so that every toy fits the Panda's 8 cm hand one way round (the
# squirrel, bunny racer, raccoon and rahzar are thicker); the low-cost arms' jaws, at their layout
# scale, open wider than the Panda's in layout units.
MAX_SMALLEST_EXTENT = 0.07
MIN_LIMB_HALF = 0.008  # m: no limb thinner than 1.6 cm at scale 1
DENSITY = 300.0  # kg/m³ of the primitives: hollow plastic toys of about 0.1 kg
FRICTION = 0.9  # sliding, as ScalingUp's toys
# Torsional and rolling friction (m at scale 1, scaled with the toy; condim 6): MuJoCo gives an
# ellipsoid resting on a box one contact point, and without rolling friction round toys keep rocking
# on the bin floor after settling.
TORSION = 0.005
ROLLING = 0.003
# Stiffer contacts than MuJoCo's default (0.02 s): with it a toy of a few centimetres dropped into a
# tote sinks millimetres into the floor box and stays wedged there.
SOLREF = (0.005, 1.0)
KINDS = ("box", "capsule", "ellipsoid")
# Capsule quaternions that turn MuJoCo's capsule axis (local z) onto x, y or z.
_AXIS_QUAT = (
    (np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0),
    (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0),
    (1.0, 0.0, 0.0, 0.0),
)


@dataclass(frozen=True)
class Piece:
    """One primitive of a toy: MuJoCo `size` and pose in the toy's frame (ScalingUp metres)."""

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Toy:
    name: str
    extents: tuple[float, float, float]  # of the union's bounding box, after the cap
    pieces: tuple[Piece, ...]

    @property
    def key(self) -> str:
        return self.name.replace(" ", "_")


def capped_extents(extents) -> np.ndarray:
    e = np.asarray(extents, float).copy()
    i = int(np.argmin(e))
    e[i] = min(e[i], MAX_SMALLEST_EXTENT)
    return e


def make_toy(name: str, extents) -> Toy:
    """The toy `name`: its pieces drawn from a generator seeded by the name, fitted to `extents`."""
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    half = capped_extents(extents) / 2
    a1, a2, a3 = np.argsort(-half, kind="stable")  # longest, middle, shortest axis
    n_pieces = int(rng.integers(2, 7))
    boxes: list[tuple[str, np.ndarray, np.ndarray]] = []  # (kind, lo, hi)

    lo, hi = -half.copy(), half.copy()  # torso: the whole longest axis, up from the bottom face
    w2 = rng.uniform(0.4, 0.85) * half[a2]
    c2 = rng.uniform(-half[a2] + w2, half[a2] - w2)
    lo[a2], hi[a2] = c2 - w2, c2 + w2
    hi[a3] = -half[a3] + 2 * rng.uniform(0.45, 0.8) * half[a3]
    boxes.append(_fit(str(rng.choice(KINDS)), lo, hi, long=a1, keep={a3: "lo"}))

    torso_lo, torso_hi = boxes[0][1][a3], boxes[0][2][a3]
    lo, hi = -half.copy(), half.copy()  # cross piece: the whole middle axis, down from the top face
    w1 = rng.uniform(0.15, 0.45) * half[a1]
    c1 = rng.uniform(-half[a1] + w1, half[a1] - w1)
    lo[a1], hi[a1] = c1 - w1, c1 + w1
    lo[a3] = rng.uniform(torso_lo + 0.25 * (torso_hi - torso_lo), torso_hi - 0.1 * (torso_hi - torso_lo))
    cross = _fit(str(rng.choice(KINDS)), lo, hi, long=a2, keep={a3: "hi"})
    if cross[1][a3] >= torso_hi:  # a capsule's round section lifted it off the torso
        cross = ("box", lo, hi)
    boxes.append(cross)

    for _ in range(n_pieces - 2):  # limbs: inside the box, centred in an earlier piece
        _, alo, ahi = boxes[int(rng.integers(len(boxes)))]
        w = np.minimum(np.maximum(rng.uniform(0.2, 0.5, 3) * half, MIN_LIMB_HALF), half)
        centre = np.clip(rng.uniform(alo, ahi), -half + w, half - w)
        boxes.append(_fit(str(rng.choice(KINDS)), centre - w, centre + w, long=int(np.argmax(w)), keep={}))

    pieces = tuple(_piece(kind, lo, hi, rng) for kind, lo, hi in boxes)
    return Toy(name, tuple(2 * half), pieces)


def _fit(kind: str, lo: np.ndarray, hi: np.ndarray, *, long: int, keep: dict[int, str]):
    """A piece of `kind` in the box [lo, hi]; a capsule along `long` gets a round section, shrunk
    toward the face named in `keep` (axis -> "lo"/"hi") or its centre. Too stubby for a capsule:
    an ellipsoid."""
    if kind != "capsule":
        return kind, lo, hi
    lo, hi = lo.copy(), hi.copy()
    cross = [a for a in range(3) if a != long]
    r = min((hi[a] - lo[a]) / 2 for a in cross)
    if (hi[long] - lo[long]) / 2 < 1.2 * r:
        return "ellipsoid", lo, hi
    for a in cross:
        side = keep.get(a)
        if side == "lo":
            hi[a] = lo[a] + 2 * r
        elif side == "hi":
            lo[a] = hi[a] - 2 * r
        else:
            mid = (lo[a] + hi[a]) / 2
            lo[a], hi[a] = mid - r, mid + r
    return kind, lo, hi


def _piece(kind: str, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator) -> Piece:
    half, centre = (hi - lo) / 2, (hi + lo) / 2
    rgba = (*(float(v) for v in rng.uniform(0.1, 0.95, 3)), 1.0)
    if kind == "capsule":
        long = int(np.argmax(half))
        r = float(min(half[a] for a in range(3) if a != long))
        size: tuple[float, ...] = (r, float(half[long]) - r)
        quat = _AXIS_QUAT[long]
    else:
        size, quat = tuple(float(v) for v in half), (1.0, 0.0, 0.0, 0.0)
    return Piece(kind, size, tuple(float(v) for v in centre), quat, rgba)


def toys(split: str) -> list[Toy]:
    """The toys of a split ("train" or "test"), in table order."""
    if split not in SPLITS:
        raise ValueError(f"unknown toy_split {split!r}; choose one of: {', '.join(SPLITS)}")
    return [make_toy(name, extents) for name, extents in SPLITS[split].items()]


def add_toy_geoms(body: mujoco.MjsBody, toy: Toy, scale: float) -> None:
    for i, p in enumerate(toy.pieces):
        geom = add_primitive(
            body,
            p.kind,
            p.size,
            scale,
            pos=p.pos,
            quat=p.quat,
            rgba=p.rgba,
            friction=(FRICTION, TORSION * scale, ROLLING * scale),
            name=f"toy/{toy.key}/{i}",
        )
        geom.condim = 6
        geom.priority = 1
        geom.solref = list(SOLREF)
        geom.density = DENSITY


# Per-body and per-dof fields that depend on the body's mass distribution alone (a free body is its
# own kinematic tree), copied from a model holding only the chosen toy.
_BODY_FIELDS = ("body_mass", "body_subtreemass", "body_inertia", "body_ipos", "body_iquat", "body_invweight0")
_DOF_FIELDS = ("dof_invweight0", "dof_M0")


class ToyBank:
    """The toys of a split on one free body; `select` makes one of them the body."""

    def __init__(self, split: str):
        self.toys = toys(split)
        self._inertials: list[dict[str, np.ndarray]] = []
        self._model: mujoco.MjModel | None = None

    def __len__(self) -> int:
        return len(self.toys)

    def build(self, body: mujoco.MjsBody, scale: float) -> None:
        """Add every toy's geoms to `body` and measure each toy's inertial fields at `scale`."""
        import mujoco

        self._inertials = []
        for toy in self.toys:
            add_toy_geoms(body, toy, scale)
            alone = mujoco.MjSpec()
            solo = alone.worldbody.add_body(name="toy")
            solo.add_freejoint()
            add_toy_geoms(solo, toy, scale)
            m = alone.compile()
            self._inertials.append(
                {f: getattr(m, f)[1].copy() for f in _BODY_FIELDS}
                | {f: getattr(m, f)[:6].copy() for f in _DOF_FIELDS}
            )

    def bind(self, model: mujoco.MjModel, body_name: str) -> None:
        """Find the toys' geoms in the compiled scene and keep their compiled collision and look."""
        import mujoco

        body = model.body(body_name)
        self._model, self._body = model, body.id
        self._dofs = slice(int(model.jnt_dofadr[body.jntadr[0]]), int(model.jnt_dofadr[body.jntadr[0]]) + 6)
        self._geoms = [
            np.array([model.geom(f"toy/{toy.key}/{i}").id for i in range(len(toy.pieces))])
            for toy in self.toys
        ]
        every = np.concatenate(self._geoms)
        self._every = every
        self._collision = (model.geom_contype[every].copy(), model.geom_conaffinity[every].copy())
        self._alpha = model.geom_rgba[every, 3].copy()
        self._aabb = model.geom_aabb[every].copy()
        # A box of zero size at the body origin, in each geom's frame.
        rot = np.zeros((len(every), 9))
        for k, g in enumerate(every):
            mujoco.mju_quat2Mat(rot[k], model.geom_quat[g])
        self._origin_aabb = np.zeros_like(self._aabb)
        self._origin_aabb[:, :3] = -np.einsum("gji,gj->gi", rot.reshape(-1, 3, 3), model.geom_pos[every])
        model.body_sameframe[body.id] = 0  # the inertial frame moves with the toy

    def select(self, index: int) -> None:
        """Make toy `index` the body: its geoms collide and render, its mass distribution is the body's."""
        if not 0 <= index < len(self.toys):
            raise ValueError(f"toy index {index} out of range 0..{len(self.toys) - 1}")
        m = self._model
        on = np.isin(self._every, self._geoms[index])
        m.geom_contype[self._every] = np.where(on, self._collision[0], 0)
        m.geom_conaffinity[self._every] = np.where(on, self._collision[1], 0)
        m.geom_rgba[self._every, 3] = np.where(on, self._alpha, 0.0)
        m.geom_aabb[self._every] = np.where(on[:, None], self._aabb, self._origin_aabb)
        fields = self._inertials[index]
        for f in _BODY_FIELDS:
            getattr(m, f)[self._body] = fields[f]
        for f in _DOF_FIELDS:
            getattr(m, f)[self._dofs] = fields[f]
