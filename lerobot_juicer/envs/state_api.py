"""What success checks and the LLM see of a scene: named links, their joints, contacts and boxes.

Scenes name every object as a body tree: the root body is `part/<object>` and each descendant is
`part/<object>/<link>`. A link's name is its last path component with `_` read as a space, the root
link's name is the object's name; `"<link>"` and `"<object> <link>"` both resolve, a link name shared
by two objects only in the qualified form. Bodies outside `part/` are the robot (`robot/...`) or the
world. `snapshot` turns MjModel/MjData into an immutable `EnvState`; the `check_*` predicates and
`scene_tree` take that state first and then names, as LLM-written success code calls them.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import numpy as np

from lerobot_juicer.envs.naming import PART_PREFIX, ROBOT_PREFIX

if TYPE_CHECKING:
    import mujoco

ROBOT = "robot"  # `other_object` of a contact with a robot geom
WORLD = "world"  # `other_object` and `other_link` of a contact with any other non-object geom
ACTIVATION_FRACTION = 0.2  # a joint is activated within this fraction of its range from the high end
# vol(box(containee) ∩ box(container)) / vol(box(containee)) must exceed this; see `check_inside`.
CONTAINMENT = 0.25

Vec3 = tuple[float, float, float]
JointKind = Literal["revolute", "prismatic", "free", "ball"]
# MuJoCo's mjtJoint values (fixed by its C API): free 0, ball 1, slide 2, hinge 3.
_KINDS: dict[int, JointKind] = {3: "revolute", 2: "prismatic", 0: "free", 1: "ball"}
_SCALAR_KINDS = ("revolute", "prismatic")
_WIDTH = {"revolute": 1, "prismatic": 1, "free": 7, "ball": 4}  # qpos entries per joint
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


@dataclass(frozen=True, eq=False)
class Contact:
    """One contact seen from `self_link`; `normal` is unit length and points from self toward other."""

    self_link: str
    other_link: str
    other_object: str
    position: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True, eq=False)
class JointState:
    """A joint in world coordinates; `low`/`high` are None for free, ball and unlimited joints."""

    name: str
    kind: JointKind
    low: float | None
    high: float | None
    value: float | np.ndarray  # scalar for revolute/prismatic, the qpos slice (7 or 4) otherwise
    axis: np.ndarray
    position: np.ndarray  # the anchor; a slide's anchor stays where its body sits at q = 0
    link: str


@dataclass(frozen=True, eq=False)
class LinkState:
    """A body of an object; `aabb` is the world axis-aligned box (lo, hi) around its own geoms only."""

    name: str
    object: str
    body_id: int
    position: np.ndarray
    quaternion: np.ndarray  # w, x, y, z
    rotation: np.ndarray  # 3x3, the same orientation
    _table: _ContactTable = field(repr=False)
    _kinematics: _Kinematics = field(repr=False)
    _index: int = field(repr=False)

    @cached_property
    def velocity(self) -> np.ndarray:
        """Linear (world, at the body origin), then angular (world)."""
        return self._kinematics.velocities[self._index]

    @cached_property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the world axis-aligned box around this body's own geoms."""
        lo, hi, _, _ = self._kinematics.boxes
        return lo[self._index], hi[self._index]

    @cached_property
    def local_aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """The same geoms' box in this body's frame."""
        _, _, lo, hi = self._kinematics.boxes
        return lo[self._index], hi[self._index]

    @cached_property
    def contacts(self) -> tuple[Contact, ...]:
        """This link's active contacts at the snapshot's instant, normals pointing away from it."""
        return self._table.of_link(self._index)


@dataclass(frozen=True, eq=False)
class ObjectState:
    name: str
    links: dict[str, LinkState]  # body order; the root link first, named like the object
    joints: dict[str, JointState]


@dataclass(frozen=True, eq=False)
class EnvState:
    """Everything the predicates read, taken at one instant."""

    objects: dict[str, ObjectState]
    ee_position: np.ndarray
    ee_rotation: np.ndarray  # 3x3, world
    gripper_closed: bool
    grasped: frozenset[str]  # names of free objects a gripper geom touches while the gripper is closed
    time: float
    index: SceneIndex = field(repr=False)

    def link(self, name: str) -> LinkState:
        ref = self.index.links[self.index.resolve(name)]
        return self.objects[ref.object].links[ref.name]

    def joint(self, name: str) -> JointState | None:
        """The joint that moves the named part (see `SceneIndex` for the rule), None when none does."""
        j = self.index.link_joint[self.index.resolve(name)]
        ref = None if j is None else self.index.joints[j]
        return None if ref is None else self.objects[ref.object].joints[ref.name]

    def names(self) -> list[str]:
        return self.index.names()


@dataclass(frozen=True)
class _LinkRef:
    name: str
    object: str
    body: int
    depth: int  # bodies between this link and its object's root link
    parent: int | None  # link index of the parent body, None for the root link


@dataclass(frozen=True)
class _JointRef:
    name: str
    object: str
    link: str
    joint_id: int
    kind: JointKind
    qposadr: int
    limits: tuple[float, float] | None


def _key(name: str) -> str:
    return " ".join(name.replace("_", " ").casefold().split())


class SceneIndex:
    """Names, body tree and joint lookup of one compiled model; built once per model (`for_model`).

    Joint rule: a link's own first non-free joint; else its nearest ancestor link's own non-free joint
    (a drawer handle resolves to the drawer's slide); else, for a root link, the first non-free joint
    among its descendants in body order (a mailbox resolves to its lid hinge).
    """

    _cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @classmethod
    def for_model(cls, model: mujoco.MjModel) -> SceneIndex:
        index = cls._cache.get(model)
        if index is None:
            index = cls._cache[model] = cls(model)
        return index

    def __init__(self, model: mujoco.MjModel):
        self.links: list[_LinkRef] = []
        self.objects: dict[str, list[int]] = {}  # object name -> its link indices in body order
        link_of_body = np.full(model.nbody, -1, dtype=int)
        for body in range(model.nbody):
            name = model.body(body).name
            if not name.startswith(PART_PREFIX):
                continue
            parts = name[len(PART_PREFIX) :].split("/")
            obj = parts[0].replace("_", " ")
            if len(parts) == 1:
                if obj in self.objects:
                    raise ValueError(f"two objects are named {obj!r} (body '{name}')")
                parent, depth = None, 0
                self.objects[obj] = []
            else:
                parent = int(link_of_body[model.body_parentid[body]])
                if parent < 0 or self.links[parent].object != obj:
                    raise ValueError(f"body '{name}' must be a descendant of body 'part/{parts[0]}'")
                depth = self.links[parent].depth + 1
            link_of_body[body] = len(self.links)
            self.objects[obj].append(len(self.links))
            self.links.append(
                _LinkRef(parts[-1].replace("_", " ") if parent is not None else obj, obj, body, depth, parent)
            )
        self.link_bodies = np.array([ref.body for ref in self.links], dtype=int)
        self.geom_link = link_of_body[model.geom_bodyid]
        body_names = [model.body(int(b)).name for b in model.geom_bodyid]
        self.geom_robot_link = [n.removeprefix(ROBOT_PREFIX) for n in body_names]
        self.named_robot_geoms = np.array([n.startswith(ROBOT_PREFIX) for n in body_names], dtype=bool)
        adr, num = model.body_geomadr[self.link_bodies], model.body_geomnum[self.link_bodies]
        self.links_with_geoms = w = np.flatnonzero(num > 0)
        self.box_geoms = np.concatenate([np.arange(adr[i], adr[i] + num[i]) for i in w] or [[]]).astype(int)
        self.box_starts = 8 * np.concatenate([[0], np.cumsum(num[w])[:-1]]).astype(int)
        self.box_owner = np.repeat(w, 8 * num[w])  # link index of each box corner
        self._index_joints(model, link_of_body)
        self._index_names(model)

    def _index_joints(self, model: mujoco.MjModel, link_of_body: np.ndarray) -> None:
        self.joints: list[_JointRef] = []
        own: list[int | None] = [None] * len(self.links)
        free_roots: set[str] = set()
        for j in range(model.njnt):
            link = int(link_of_body[model.jnt_bodyid[j]])
            if link < 0:
                continue
            ref = self.links[link]
            kind = _KINDS[int(model.jnt_type[j])]
            base = model.joint(j).name.rsplit("/", 1)[-1].replace("_", " ") or f"{ref.name} joint"
            name, n = base, 1
            while any(o.name == name and o.object == ref.object for o in self.joints):
                n += 1
                name = f"{base} {n}"
            limits = tuple(map(float, model.jnt_range[j])) if model.jnt_limited[j] else None
            self.joints.append(
                _JointRef(name, ref.object, ref.name, j, kind, int(model.jnt_qposadr[j]), limits)
            )
            if kind in _SCALAR_KINDS and own[link] is None:
                own[link] = len(self.joints) - 1
            if kind == "free" and ref.parent is None:
                free_roots.add(ref.object)
        inherited: list[int | None] = []
        for i, ref in enumerate(self.links):  # parents come before children in body order
            inherited.append(own[i] if own[i] is not None or ref.parent is None else inherited[ref.parent])
        for members in self.objects.values():
            root = members[0]
            if inherited[root] is None:
                inherited[root] = next((own[m] for m in members if own[m] is not None), None)
        self.link_joint = inherited
        self.free_object_geom = np.array(
            [g >= 0 and self.links[g].object in free_roots for g in self.geom_link], dtype=bool
        )

    def _index_names(self, model: mujoco.MjModel) -> None:
        """Precedence: object names, then qualified link names, then body names, then link names."""
        self._keys = {_key(obj): members[0] for obj, members in self.objects.items()}
        qualified = {i: f"{r.object} {r.name}" for i, r in enumerate(self.links) if r.parent is not None}
        for i, name in qualified.items():
            self._keys.setdefault(_key(name), i)
        for i, ref in enumerate(self.links):
            self._keys.setdefault(_key(model.body(ref.body).name), i)
        by_short: dict[str, list[int]] = {}
        for i in qualified:
            by_short.setdefault(_key(self.links[i].name), []).append(i)
        self._ambiguous = {k: [qualified[i] for i in m] for k, m in by_short.items() if len(m) > 1}
        for short, members in by_short.items():
            if len(members) == 1:
                self._keys.setdefault(short, members[0])
        self.preferred = [  # one name per link: the short one where it is unambiguous
            ref.name if self._keys.get(_key(ref.name)) == i else qualified[i]
            for i, ref in enumerate(self.links)
        ]
        self._all = list(
            dict.fromkeys(n for i, p in enumerate(self.preferred) for n in (p, qualified.get(i, p)))
        )

    def try_resolve(self, name: str) -> int | None:
        return self._keys.get(_key(name))

    def resolve(self, name: str) -> int:
        """Link index of an object or part name; a one-line ValueError lists the scene's names."""
        link = self._keys.get(_key(name))
        if link is not None:
            return link
        if _key(name) in self._ambiguous:
            raise ValueError(f"ambiguous part {name!r}; say one of: {', '.join(self._ambiguous[_key(name)])}")
        raise ValueError(f"unknown object or part {name!r}; the scene has: {', '.join(self.preferred)}")

    def names(self) -> list[str]:
        """Every resolvable name with spaces, in body order (underscore spellings resolve too)."""
        return list(self._all)


def _mask(mask: np.ndarray, model: mujoco.MjModel, what: str) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.shape != (model.ngeom,) or mask.dtype != bool:
        raise ValueError(f"{what} must be a bool array of shape ({model.ngeom},), not {mask.shape}")
    return mask


def _boxes(
    model: mujoco.MjModel, data: mujoco.MjData | _Kinematics, index: SceneIndex
) -> tuple[np.ndarray, ...]:
    """(lo, hi) per link around its own geoms, in world axes and in its body frame (no geoms: its origin)."""
    bodies = index.link_bodies
    lo, local_lo = data.xpos[bodies].copy(), np.zeros((len(bodies), 3))
    hi, local_hi = lo.copy(), local_lo.copy()
    geoms = index.box_geoms
    if len(geoms):
        aabb = model.geom_aabb[geoms]
        corners = aabb[:, None, :3] + aabb[:, None, 3:] * _CORNERS
        world = corners @ data.geom_xmat[geoms].reshape(-1, 3, 3).transpose(0, 2, 1)
        world = (world + data.geom_xpos[geoms][:, None]).reshape(-1, 3)
        owner = bodies[index.box_owner]  # body of each corner row
        local = ((world - data.xpos[owner])[:, None, :] @ data.xmat[owner].reshape(-1, 3, 3))[:, 0]
        w, starts = index.links_with_geoms, index.box_starts
        lo[w], hi[w] = np.minimum.reduceat(world, starts), np.maximum.reduceat(world, starts)
        local_lo[w] = np.minimum.reduceat(local, starts)
        local_hi[w] = np.maximum.reduceat(local, starts)
    return lo, hi, local_lo, local_hi


def _velocities(model: mujoco.MjModel, data: mujoco.MjData | _Kinematics, index: SceneIndex) -> np.ndarray:
    """(linear at the body origin, angular), world axes, from the com-based `cvel`."""
    bodies = index.link_bodies
    cvel = data.cvel[bodies]
    offset = data.xpos[bodies] - data.subtree_com[model.body_rootid[bodies]]
    w = cvel[:, :3]
    cross = w[:, [1, 2, 0]] * offset[:, [2, 0, 1]] - w[:, [2, 0, 1]] * offset[:, [1, 2, 0]]
    return np.hstack([cvel[:, 3:] + cross, w])


class _Kinematics:
    """The frames a snapshot was taken at (copied), with boxes and velocities computed on first use."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex):
        self.model, self.index = model, index
        self.xpos, self.xmat = data.xpos.copy(), data.xmat.copy()
        self.geom_xpos, self.geom_xmat = data.geom_xpos.copy(), data.geom_xmat.copy()
        self.cvel, self.subtree_com = data.cvel.copy(), data.subtree_com.copy()

    @cached_property
    def boxes(self) -> tuple[np.ndarray, ...]:
        arrays = _boxes(self.model, self, self.index)
        for array in arrays:
            array.flags.writeable = False
        return arrays

    @cached_property
    def velocities(self) -> np.ndarray:
        velocity = _velocities(self.model, self, self.index)
        velocity.flags.writeable = False
        return velocity


class _ContactTable:
    """A snapshot's active contacts as arrays; `Contact` objects are made per link on first use, so a
    check that reads two links does not pay for every contact in the scene."""

    def __init__(self, data: mujoco.MjData, index: SceneIndex, robot: np.ndarray):
        con = data.contact
        geoms = con.geom
        sides = index.geom_link[geoms]
        keep = np.flatnonzero((con.exclude == 0) & (sides.max(axis=1) >= 0) & (geoms.min(axis=1) >= 0))
        self.geoms, self.sides = geoms[keep], sides[keep]
        self.positions, self.normals = con.pos[keep], con.frame[keep, :3]  # normals as seen from geom1
        for array in (self.positions, self.normals):
            array.flags.writeable = False
        self.index, self.robot = index, robot

    def touched(self, gripper: np.ndarray) -> set[str]:
        """Free objects that a gripper geom touches."""
        links, free = self.index.links, self.index.free_object_geom
        out = set()
        for col, other in ((0, 1), (1, 0)):
            rows = (self.sides[:, col] >= 0) & gripper[self.geoms[:, other]] & free[self.geoms[:, col]]
            out.update(links[i].object for i in self.sides[rows, col].tolist())
        return out

    def of_link(self, link: int) -> tuple[Contact, ...]:
        links, index = self.index.links, self.index
        out = []
        for col, other_col, sign in ((0, 1, 1.0), (1, 0, -1.0)):
            for row in np.flatnonzero(self.sides[:, col] == link).tolist():
                other, other_geom = int(self.sides[row, other_col]), int(self.geoms[row, other_col])
                if other >= 0:
                    obj, name = links[other].object, links[other].name
                elif self.robot[other_geom]:
                    obj, name = ROBOT, index.geom_robot_link[other_geom]
                else:
                    obj, name = WORLD, WORLD
                normal = self.normals[row] if sign > 0 else -self.normals[row]
                normal.flags.writeable = False
                out.append(Contact(links[link].name, name, obj, self.positions[row], normal))
        return tuple(out)


def _joint_states(data: mujoco.MjData, index: SceneIndex) -> dict[str, dict[str, JointState]]:
    per_object: dict[str, dict[str, JointState]] = {obj: {} for obj in index.objects}
    ids = [ref.joint_id for ref in index.joints]
    axes, anchors = data.xaxis[ids], data.xanchor[ids]
    axes.flags.writeable = anchors.flags.writeable = False
    for i, ref in enumerate(index.joints):
        value = data.qpos[ref.qposadr : ref.qposadr + _WIDTH[ref.kind]].copy()
        value = float(value[0]) if len(value) == 1 else value
        low, high = ref.limits if ref.limits is not None else (None, None)
        per_object[ref.object][ref.name] = JointState(
            ref.name, ref.kind, low, high, value, axes[i], anchors[i], ref.link
        )
    return per_object


def snapshot(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    gripper_geoms: np.ndarray,
    robot_geoms: np.ndarray,
    ee_site: int,
    gripper_closed: bool,
) -> EnvState:
    """The state of every `part/` object as of the last forward pass (positions, contacts, velocities).

    `gripper_geoms` and `robot_geoms` are bool masks over geoms; geoms of `robot/` bodies count as robot
    too. An object is grasped when the gripper is closed and a gripper geom touches one of its geoms while
    its root body has a free joint.
    """
    index = SceneIndex.for_model(model)
    gripper = _mask(gripper_geoms, model, "gripper_geoms")
    robot = _mask(robot_geoms, model, "robot_geoms") | index.named_robot_geoms
    if not 0 <= ee_site < model.nsite:
        raise ValueError(f"ee_site must be a site id in 0..{model.nsite - 1}, got {ee_site}")
    kinematics = _Kinematics(model, data, index)
    bodies = index.link_bodies
    pos, quat, mat = data.xpos[bodies], data.xquat[bodies], data.xmat[bodies].reshape(-1, 3, 3)
    for array in (pos, quat, mat):
        array.flags.writeable = False
    table = _ContactTable(data, index, robot)
    touched = table.touched(gripper) if gripper_closed else set()
    joints = _joint_states(data, index)
    objects = {}
    for obj, members in index.objects.items():
        links = {}
        for i in members:
            ref = index.links[i]
            links[ref.name] = LinkState(
                ref.name, obj, ref.body, pos[i], quat[i], mat[i], table, kinematics, i
            )
        objects[obj] = ObjectState(obj, links, joints[obj])
    ee = (data.site_xpos[ee_site].copy(), data.site_xmat[ee_site].reshape(3, 3).copy())
    grasped = frozenset(touched)
    return EnvState(objects, *ee, bool(gripper_closed), grasped, float(data.time), index)


def _contacts_between(state: EnvState, a: str, b: str) -> list[Contact]:
    """Contacts on link(a) whose other side is link(b); `b` may also be "world" or "robot"."""
    link = state.link(a)
    if state.index.try_resolve(b) is None and _key(b) in (WORLD, ROBOT):
        return [c for c in link.contacts if c.other_object == _key(b)]
    other = state.link(b)
    return [c for c in link.contacts if c.other_link == other.name and c.other_object == other.object]


def check_contact(state: EnvState, a: str, b: str) -> bool:
    """Whether link `a` touches link `b` (either may be "world" or "robot", which match any such geom).

    Exact links, as ScalingUp's code checks (its paper says "or any of their parts"): "drawer" is the
    cabinet's own body, so an object lying in the top drawer touches "top drawer", not "drawer".
    """
    if state.index.try_resolve(a) is None and _key(a) in (WORLD, ROBOT):
        a, b = b, a
    return bool(_contacts_between(state, a, b))


def _scalar_joint(state: EnvState, name: str) -> JointState:
    joint = state.joint(name)
    if joint is None:
        index = state.index
        movable = [n for i, n in enumerate(index.preferred) if index.link_joint[i] is not None]
        raise ValueError(f"part {name!r} has no joint; parts with joints: {', '.join(movable) or 'none'}")
    if joint.low is None or joint.high is None or joint.high <= joint.low:
        raise ValueError(f"joint {joint.name!r} of part {name!r} has no range to be activated in")
    return joint


def check_activated(state: EnvState, name: str) -> bool:
    """Whether the joint moving `name` is within 20 % of its range from its high end (opened, pressed)."""
    joint = _scalar_joint(state, name)
    return abs(joint.high - joint.value) < ACTIVATION_FRACTION * (joint.high - joint.low)


def check_deactivated(state: EnvState, name: str) -> bool:
    """Whether the joint moving `name` is within 20 % of its range from its low end (closed, released)."""
    joint = _scalar_joint(state, name)
    return abs(joint.value - joint.low) < ACTIVATION_FRACTION * (joint.high - joint.low)


check_opened = check_activated
check_closed = check_deactivated


def check_on_top_of(
    state: EnvState, top: str, bottom: str, up: Vec3 = (0, 0, 1), threshold: float = 0.99
) -> bool:
    """Whether `top` touches `bottom` (may be "world") and the mean contact normal, from bottom toward
    top, has a dot product with `up` above `threshold`."""
    contacts = _contacts_between(state, top, bottom)
    if not contacts:
        return False
    up_unit = np.asarray(up, dtype=float) / np.linalg.norm(up)
    # On top's contacts the normal points from top toward bottom, hence the minus sign.
    return float(np.mean([-(c.normal @ up_unit) for c in contacts])) > threshold


def containment(state: EnvState, containee: str, container: str) -> float:
    """Fraction of the containee's box inside the container's, both boxed in the container's body frame.

    For an axis-aligned container this is the world-AABB ratio; for a yawed one it leaves out the
    corners that a world-aligned box adds around the container.
    """
    inner, outer = state.link(containee), state.link(container)
    lo, hi = inner.local_aabb
    world = (lo + (hi - lo) * (_CORNERS + 1) / 2) @ inner.rotation.T + inner.position
    framed = (world - outer.position) @ outer.rotation
    lo_a, hi_a = framed.min(axis=0), framed.max(axis=0)
    lo_b, hi_b = outer.local_aabb
    volume = float(np.prod(hi_a - lo_a))
    if volume <= 0.0:
        raise ValueError(f"part {containee!r} has a flat or empty box and cannot be inside anything")
    overlap = np.clip(np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b), 0.0, None)
    return float(np.prod(overlap)) / volume


def check_inside(state: EnvState, containee: str, container: str, threshold: float = CONTAINMENT) -> bool:
    """Whether more than `threshold` of the containee's box lies in the container's box (`containment`).

    CONTAINMENT = 0.25 follows ScalingUp's code (its paper says 75 %). Boxed in the container's frame,
    objects resting in a container measure 1.0 (a 4 cm block on a 16x16x8 cm box's floor, a 0.2 m
    package standing in a 0.25 m mailbox) and objects beside it under 0.01, so any value in between
    separates them; a tall object standing in a shallow box (the 0.2 m package in the 8 cm box: 0.35)
    is inside only below its height fraction, hence the code's 0.25 rather than the paper's 0.75.
    """
    return containment(state, containee, container) > threshold


def scene_tree(
    state: EnvState,
    line_prefix: str = "",
    object_bullet: str = "-",
    link_bullet: str = "+",
    indent: str = "   ",
) -> str:
    """One line per object, then its links indented by depth below the root link."""
    lines = []
    for obj, members in state.index.objects.items():
        lines.append(f"{line_prefix}{object_bullet} {obj}")
        for i in members[1:]:  # body ids are depth-first, so each link follows its parent
            ref = state.index.links[i]
            lines.append(f"{line_prefix}{indent * ref.depth}{link_bullet} {ref.name}")
    return "\n".join(lines)
