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
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Literal, TypeVar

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
_UNIT_CORNERS = (_CORNERS + 1) / 2  # the same corners of the unit cube [0, 1]^3
_KEY_CACHE_SIZE = 4096  # distinct spellings whose `_key` is remembered
V = TypeVar("V")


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
    _frame: _Frame = field(repr=False)
    _index: int = field(repr=False)

    @cached_property
    def velocity(self) -> np.ndarray:
        """Linear (world, at the body origin), then angular (world)."""
        return self._frame.velocities[self._index]

    @cached_property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the world axis-aligned box around this body's own geoms."""
        lo, hi = self._frame.world_boxes
        return lo[self._index], hi[self._index]

    @cached_property
    def local_aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """The same geoms' box in this body's frame."""
        boxes = self._frame.local_boxes
        return boxes.lo[self._index], boxes.hi[self._index]

    @cached_property
    def contacts(self) -> tuple[Contact, ...]:
        """This link's active contacts at the snapshot's instant, normals pointing away from it."""
        return self._frame.contacts.of_link(self._index)


class _LazyMap(Mapping[str, V]):
    """A read-only name -> state mapping whose values are built (once) on first access."""

    __slots__ = ("_keys", "_build")

    def __init__(self, keys: dict[str, int], build: Callable[[int], V]):
        self._keys, self._build = keys, build

    def __getitem__(self, name: str) -> V:
        return self._build(self._keys[name])

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __repr__(self) -> str:
        return repr(dict(self.items()))


@dataclass(frozen=True, eq=False)
class ObjectState:
    name: str
    links: Mapping[str, LinkState]  # body order; the root link first, named like the object
    joints: Mapping[str, JointState]


@dataclass(frozen=True, eq=False)
class EnvState:
    """Everything the predicates read, taken at one instant."""

    objects: Mapping[str, ObjectState]  # body order
    ee_position: np.ndarray
    ee_rotation: np.ndarray  # 3x3, world
    gripper_closed: bool
    grasped: frozenset[str]  # names of free objects a gripper geom touches while the gripper is closed
    time: float
    index: SceneIndex = field(repr=False)
    _frame: _Frame = field(repr=False)

    def link(self, name: str) -> LinkState:
        return self._frame.link(self.index.resolve(name))

    def joint(self, name: str) -> JointState | None:
        """The joint that moves the named part (see `SceneIndex` for the rule), None when none does."""
        j = self.index.link_joint[self.index.resolve(name)]
        return None if j is None else self._frame.joint(j)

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


@lru_cache(maxsize=_KEY_CACHE_SIZE)
def _cached_key(name: str) -> str:
    return " ".join(name.replace("_", " ").casefold().split())


def _key(name: str) -> str:
    """The spelling names are compared in: casefolded, `_` read as a space, runs of spaces as one."""
    if type(name) is str:
        return _cached_key(name)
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
        self.geom_link_list: list[int] = self.geom_link.tolist()
        body_names = [model.body(int(b)).name for b in model.geom_bodyid]
        self.geom_robot_link = [n.removeprefix(ROBOT_PREFIX) for n in body_names]
        self.named_robot_geoms = np.array([n.startswith(ROBOT_PREFIX) for n in body_names], dtype=bool)
        adr, num = model.body_geomadr[self.link_bodies], model.body_geomnum[self.link_bodies]
        self.links_with_geoms = w = np.flatnonzero(num > 0)
        self.box_geoms = np.concatenate([np.arange(adr[i], adr[i] + num[i]) for i in w] or [[]]).astype(int)
        self.box_starts = 8 * np.concatenate([[0], np.cumsum(num[w])[:-1]]).astype(int)
        self.box_owner = np.repeat(w, 8 * num[w])  # link index of each box corner
        self.link_roots = model.body_rootid[self.link_bodies]
        self._index_geom_frames(model)
        self._index_joints(model, link_of_body)
        self._index_names(model)
        self.object_links = {o: {self.links[i].name: i for i in m} for o, m in self.objects.items()}
        self.object_joints: dict[str, dict[str, int]] = {o: {} for o in self.objects}
        for j, ref in enumerate(self.joints):
            self.object_joints[ref.object][ref.name] = j
        self.object_names = list(self.objects)
        self.object_order = {o: i for i, o in enumerate(self.objects)}
        self.joint_ids = np.array([ref.joint_id for ref in self.joints], dtype=int)

    def _index_geom_frames(self, model: mujoco.MjModel) -> None:
        """Each box geom's pose in its body's frame; a compiled model keeps these fixed (`geom_aabb`,
        which a scene may swap, is read per snapshot)."""
        import mujoco

        geoms = self.box_geoms
        rot = np.zeros((len(geoms), 9))
        for k, g in enumerate(geoms.tolist()):
            mujoco.mju_quat2Mat(rot[k], model.geom_quat[g])
        self.geom_rot = rot.reshape(-1, 3, 3)
        self.geom_pos = model.geom_pos[geoms].copy()
        self._local_boxes: tuple[bytes, _LocalBoxes] | None = None

    def local_boxes(self, aabb: np.ndarray) -> _LocalBoxes:
        """The links' boxes in their body frames for `aabb` (`geom_aabb` of `box_geoms`); the last
        result is kept and returned again while `aabb` is unchanged."""
        key = aabb.tobytes()
        cached = self._local_boxes
        if cached is None or cached[0] != key:
            cached = self._local_boxes = (key, _LocalBoxes.of(self, aabb))
        return cached[1]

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


@dataclass(frozen=True, eq=False)
class _LocalBoxes:
    """Per link, the box (lo, hi) around its own geoms in its body frame (no geoms: zeros) and that box's
    8 corners; per geom, its 8 box corners in its body's frame (rows grouped by link)."""

    lo: np.ndarray
    hi: np.ndarray
    box_corners: np.ndarray  # (link, corner, xyz)
    geom_corners: np.ndarray  # (8 * geom, xyz)
    lo_list: list[list[float]]
    hi_list: list[list[float]]

    @classmethod
    def of(cls, index: SceneIndex, aabb: np.ndarray) -> _LocalBoxes:
        lo, hi = np.zeros((len(index.links), 3)), np.zeros((len(index.links), 3))
        corners = np.zeros((0, 3))
        if len(index.box_geoms):
            corners = aabb[:, None, :3] + aabb[:, None, 3:] * _CORNERS  # (geom, corner, xyz), geom frame
            corners = (corners @ index.geom_rot.transpose(0, 2, 1) + index.geom_pos[:, None]).reshape(-1, 3)
            w, starts = index.links_with_geoms, index.box_starts
            lo[w], hi[w] = np.minimum.reduceat(corners, starts), np.maximum.reduceat(corners, starts)
        box = lo[:, None] + (hi - lo)[:, None] * _UNIT_CORNERS
        for array in (lo, hi, box, corners):
            array.flags.writeable = False
        return cls(lo, hi, box, corners, lo.tolist(), hi.tolist())


def _mask(mask: np.ndarray, model: mujoco.MjModel, what: str) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.shape != (model.ngeom,) or mask.dtype != bool:
        raise ValueError(f"{what} must be a bool array of shape ({model.ngeom},), not {mask.shape}")
    return mask


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class _ContactTable:
    """A snapshot's active contacts that involve an object; `Contact` objects are made per link on first
    use, so a check that reads two links does not pay for every contact in the scene."""

    def __init__(self, copied: tuple, index: SceneIndex, robot: np.ndarray):
        geoms, exclude, self.positions, self.normals = copied  # normals as seen from geom1
        link = index.geom_link_list
        # Per kept contact: its row, the links of sides 0 and 1 (-1: not an object), their geoms.
        self.rows = [
            (row, link[g0], link[g1], g0, g1)
            for row, ((g0, g1), ex) in enumerate(zip(geoms, exclude, strict=True))
            if ex == 0 and g0 >= 0 and g1 >= 0 and (link[g0] >= 0 or link[g1] >= 0)
        ]
        self.index, self.robot = index, robot
        self._sides: dict[int, list[tuple[int, float, str, str]]] = {}

    @cached_property
    def normal_lists(self) -> list[list[float]]:
        return self.normals.tolist()

    def touched(self, gripper: np.ndarray) -> set[str]:
        """Free objects that a gripper geom touches."""
        links, free = self.index.links, self.index.free_object_geom
        out = set()
        for _, s0, s1, g0, g1 in self.rows:
            if s0 >= 0 and gripper[g1] and free[g0]:
                out.add(links[s0].object)
            if s1 >= 0 and gripper[g0] and free[g1]:
                out.add(links[s1].object)
        return out

    def sides_of(self, link: int) -> list[tuple[int, float, str, str]]:
        """(row, sign, other object, other link) of each contact of `link`: those with it on side 0 in
        contact order (sign 1), then those with it on side 1 (sign -1, the normal flipped)."""
        sides = self._sides.get(link)
        if sides is None:
            links, index = self.index.links, self.index
            sides = self._sides[link] = []
            for col, sign in ((1, 1.0), (2, -1.0)):
                for entry in self.rows:
                    if entry[col] != link:
                        continue
                    other, other_geom = entry[3 - col], entry[5 - col]
                    if other >= 0:
                        obj, name = links[other].object, links[other].name
                    elif self.robot[other_geom]:
                        obj, name = ROBOT, index.geom_robot_link[other_geom]
                    else:
                        obj, name = WORLD, WORLD
                    sides.append((entry[0], sign, obj, name))
        return sides

    def of_link(self, link: int) -> tuple[Contact, ...]:
        name = self.index.links[link].name
        return tuple(
            Contact(
                name,
                other,
                obj,
                self.positions[row],
                self.normals[row] if sign > 0 else _frozen(-self.normals[row]),
            )
            for row, sign, obj, other in self.sides_of(link)
        )


class _Frame:
    """The MjData values one snapshot copied, and the states built from them, each once, on first use."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex, robot: np.ndarray):
        bodies, joints = index.link_bodies, index.joint_ids
        self.index, self.robot = index, robot
        self.pos, self.quat = _frozen(data.xpos.take(bodies, 0)), _frozen(data.xquat.take(bodies, 0))
        self.mat = _frozen(data.xmat.take(bodies, 0).reshape(-1, 3, 3))
        self.cvel, self.com = data.cvel.take(bodies, 0), data.subtree_com.take(index.link_roots, 0)
        self.geom_aabb = model.geom_aabb.take(index.box_geoms, 0)
        self.qpos = data.qpos.copy()
        self.axes, self.anchors = _frozen(data.xaxis.take(joints, 0)), _frozen(data.xanchor.take(joints, 0))
        con = data.contact
        self.copied_contacts = (
            con.geom.tolist(),
            con.exclude.tolist(),
            _frozen(con.pos.copy()),
            _frozen(con.frame[:, :3].copy()),
        )
        self._links: list[LinkState | None] = [None] * len(index.links)
        self._joints: list[JointState | None] = [None] * len(index.joints)
        self._objects: list[ObjectState | None] = [None] * len(index.objects)

    def link(self, i: int) -> LinkState:
        state = self._links[i]
        if state is None:
            ref = self.index.links[i]
            state = LinkState(ref.name, ref.object, ref.body, self.pos[i], self.quat[i], self.mat[i], self, i)
            self._links[i] = state
        return state

    def joint(self, j: int) -> JointState:
        state = self._joints[j]
        if state is None:
            ref = self.index.joints[j]
            value = self.qpos[ref.qposadr : ref.qposadr + _WIDTH[ref.kind]].copy()
            value = float(value[0]) if len(value) == 1 else value
            low, high = ref.limits if ref.limits is not None else (None, None)
            state = JointState(ref.name, ref.kind, low, high, value, self.axes[j], self.anchors[j], ref.link)
            self._joints[j] = state
        return state

    def object(self, o: int) -> ObjectState:
        state = self._objects[o]
        if state is None:
            name = self.index.object_names[o]
            links = _LazyMap(self.index.object_links[name], self.link)
            state = ObjectState(name, links, _LazyMap(self.index.object_joints[name], self.joint))
            self._objects[o] = state
        return state

    @cached_property
    def contacts(self) -> _ContactTable:
        table = _ContactTable(self.copied_contacts, self.index, self.robot)
        del self.copied_contacts
        return table

    @cached_property
    def local_boxes(self) -> _LocalBoxes:
        return self.index.local_boxes(self.geom_aabb)

    @cached_property
    def world_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) per link around its own geoms in world axes (no geoms: its origin)."""
        lo, hi = self.pos.copy(), self.pos.copy()
        corners = self.local_boxes.geom_corners
        if len(corners):
            owner = self.index.box_owner
            world = np.einsum("nij,nj->ni", self.mat[owner], corners) + self.pos[owner]
            w, starts = self.index.links_with_geoms, self.index.box_starts
            lo[w], hi[w] = np.minimum.reduceat(world, starts), np.maximum.reduceat(world, starts)
        return _frozen(lo), _frozen(hi)

    @cached_property
    def velocities(self) -> np.ndarray:
        """(linear at the body origin, angular), world axes, from the com-based `cvel`."""
        offset = self.pos - self.com
        w = self.cvel[:, :3]
        cross = w[:, [1, 2, 0]] * offset[:, [2, 0, 1]] - w[:, [2, 0, 1]] * offset[:, [1, 2, 0]]
        return _frozen(np.hstack([self.cvel[:, 3:] + cross, w]))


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
    its root body has a free joint. Everything is copied here; objects, links, joints, contacts, boxes
    and velocities are built from the copies when first read.
    """
    index = SceneIndex.for_model(model)
    gripper = _mask(gripper_geoms, model, "gripper_geoms")
    robot = _mask(robot_geoms, model, "robot_geoms") | index.named_robot_geoms
    if not 0 <= ee_site < model.nsite:
        raise ValueError(f"ee_site must be a site id in 0..{model.nsite - 1}, got {ee_site}")
    frame = _Frame(model, data, index, robot)
    grasped = frozenset(frame.contacts.touched(gripper)) if gripper_closed else frozenset()
    ee = (data.site_xpos[ee_site].copy(), data.site_xmat[ee_site].reshape(3, 3).copy())
    objects = _LazyMap(index.object_order, frame.object)
    return EnvState(objects, *ee, bool(gripper_closed), grasped, float(data.time), index, frame)


def _contacts_between(state: EnvState, a: str, b: str) -> list[tuple[int, float]]:
    """(row, sign) in the contact table of the contacts on link(a) whose other side is link(b); `b` may
    also be "world" or "robot". The same contacts, in the same order, as `link(a).contacts` filtered."""
    link = state.index.resolve(a)
    sides = state._frame.contacts.sides_of(link)
    if state.index.try_resolve(b) is None and _key(b) in (WORLD, ROBOT):
        return [(row, sign) for row, sign, obj, _ in sides if obj == _key(b)]
    other = state.index.links[state.index.resolve(b)]
    return [(row, sign) for row, sign, obj, name in sides if name == other.name and obj == other.object]


def check_contact(state: EnvState, a: str, b: str) -> bool:
    """Whether link `a` touches link `b` (either may be "world" or "robot", which match any such geom).

    Exact links, as ScalingUp's code checks (its paper says "or any of their parts"): "drawer" is the
    cabinet's own body, so an object lying in the top drawer touches "top drawer", not "drawer".
    """
    if state.index.try_resolve(a) is None and _key(a) in (WORLD, ROBOT):
        a, b = b, a
    return bool(_contacts_between(state, a, b))


def _scalar_joint(state: EnvState, name: str) -> tuple[float, float, float]:
    """(value, low, high) of the joint moving `name`, read from the snapshot's copies."""
    index = state.index
    j = index.link_joint[index.resolve(name)]
    if j is None:
        movable = [n for i, n in enumerate(index.preferred) if index.link_joint[i] is not None]
        raise ValueError(f"part {name!r} has no joint; parts with joints: {', '.join(movable) or 'none'}")
    ref = index.joints[j]  # revolute or prismatic: `link_joint` names no other kind
    if ref.limits is None or ref.limits[1] <= ref.limits[0]:
        raise ValueError(f"joint {ref.name!r} of part {name!r} has no range to be activated in")
    return float(state._frame.qpos[ref.qposadr]), *ref.limits


def check_activated(state: EnvState, name: str) -> bool:
    """Whether the joint moving `name` is within 20 % of its range from its high end (opened, pressed)."""
    value, low, high = _scalar_joint(state, name)
    return abs(high - value) < ACTIVATION_FRACTION * (high - low)


def check_deactivated(state: EnvState, name: str) -> bool:
    """Whether the joint moving `name` is within 20 % of its range from its low end (closed, released)."""
    value, low, high = _scalar_joint(state, name)
    return abs(value - low) < ACTIVATION_FRACTION * (high - low)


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
    normals = state._frame.contacts.normal_lists
    ux, uy, uz = _unit(up)
    # `sign * normal` points from top toward bottom, hence the minus sign.
    dots = [
        -sign * (normals[row][0] * ux + normals[row][1] * uy + normals[row][2] * uz) for row, sign in contacts
    ]
    return sum(dots) / len(dots) > threshold


@lru_cache(maxsize=64)
def _cached_unit(up: tuple) -> tuple[float, float, float]:
    return tuple((np.asarray(up, dtype=float) / np.linalg.norm(up)).tolist())


def _unit(up: Vec3 | np.ndarray) -> tuple[float, float, float]:
    """`up` scaled to unit length (a zero vector gives NaNs, which no threshold passes)."""
    try:
        return _cached_unit(tuple(up))
    except TypeError:  # elements that do not hash
        return tuple((np.asarray(up, dtype=float) / np.linalg.norm(up)).tolist())


def containment(state: EnvState, containee: str, container: str) -> float:
    """Fraction of the containee's box inside the container's, both boxed in the container's body frame.

    For an axis-aligned container this is the world-AABB ratio; for a yawed one it leaves out the
    corners that a world-aligned box adds around the container.
    """
    inner, outer = state.index.resolve(containee), state.index.resolve(container)
    frame = state._frame
    boxes = frame.local_boxes
    world = boxes.box_corners[inner] @ frame.mat[inner].T + frame.pos[inner]
    framed = (world - frame.pos[outer]) @ frame.mat[outer]
    lo_a, hi_a = framed.min(axis=0).tolist(), framed.max(axis=0).tolist()
    lo_b, hi_b = boxes.lo_list[outer], boxes.hi_list[outer]
    volume = (hi_a[0] - lo_a[0]) * (hi_a[1] - lo_a[1]) * (hi_a[2] - lo_a[2])
    if volume <= 0.0:
        raise ValueError(f"part {containee!r} has a flat or empty box and cannot be inside anything")
    overlap = [max(min(hi_a[k], hi_b[k]) - max(lo_a[k], lo_b[k]), 0.0) for k in range(3)]
    return overlap[0] * overlap[1] * overlap[2] / volume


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
