"""Screw threads from two joints and two equalities: FurnitureSim's screwing, cheap and exact.

A threaded hole is a *carrier* body inside the female part, at the hole's mouth, with a slide along the
bore axis and a hinge about it, coupled by a joint equality `slide = pitch / 2π · hinge` (a right-hand
thread: turning clockwise seen from the mouth drives the part in). A weld equality, off until capture,
holds the male part to the carrier with its tip at the carrier's origin. Each physics step `Threads.step`
captures a male part whose axis lies within `max_tilt` of the bore's and whose tip is within
`max_offset` of it and has dropped to the depth where the thread meets it at its angle — a real thread
starts once per turn, so a part at angle θ meets it `pitch · θ / 2π` below the mouth, which makes the
capture free of jumps. From then on the part can only move along the helix: pushing does not drive it
in, turning does, until the slide's limit seats it. Turning it back to the thread's start releases it.

Everything the thread does lives in MuJoCo's integration state (joint positions and `eq_active`), and
the weld's relative pose is fixed when the model is built, so `mj_setState` restores a captured thread
exactly. The thread's phase relative to the female part is not modelled (any angle can start the
thread), so a seated part's turn about the axis is arbitrary: its assembly check is axial, plus the
thread turned home (`Threads.seated`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.envs.tasks.base import PART_PREFIX
from lerobot_juicer.transforms import make_pose, perpendicular, quat_wxyz

if TYPE_CHECKING:
    import mujoco

FURNITURE_PITCH = 0.0094  # m per turn: FurnitureSim's threads, measured from its meshes (9.3–9.4 mm)
# The thread's constraints (weld, helix, the carrier's limits) are stiffer than MuJoCo's defaults (time
# constant 0.02 s, impedance 0.9–0.95), which let a 20 g part sag millimetres along a thread. MuJoCo
# softens an equality by (1 − impedance) times its approximate inverse inertia, which sums the coupled
# joints' own inverse inertias: the carrier's mass and the hinge's armature keep that sum near the true
# one, so the helix holds (a bare, nearly massless carrier lets the slide run while the hinge stays).
THREAD_SOLREF = (0.005, 1.0)
THREAD_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
CARRIER_MASS = 0.01  # kg, gravity-compensated: the part feels it only along the bore
HINGE_ARMATURE = 1e-4  # kg·m²
RELEASE_TORQUE_SHARE = 0.25  # an outward turn at the start this large (× the thread's friction) frees it
# A screwed pair counts as assembled within this turn of seated: FurnitureSim's ±20° rotation test on a
# screwed pair, at its pitch, is what makes its 5 mm position band mean "screwed home".
SEAT_TOLERANCE = np.deg2rad(20.0)


_TIP_SIGN = {"-z": -1.0, "+z": 1.0}


@dataclass(frozen=True)
class Thread:
    """A threaded hole in part `female` that part `male` screws into.

    `mouth` is the hole's mouth in the female's frame and `axis` the unit vector, in that frame, that
    points into the hole. The male's screw axis is its own z axis, inserted tip first along −z (or +z
    with `tip_first="+z"`: a plain rod threaded at both ends has one thread per end), the tip `tip`
    metres from its origin. `seat_depth` is the tip's depth below the mouth when seated; the thread
    meets a part turned θ at `pitch · θ / 2π`, so it turns `seat_depth / pitch` turns at most
    (FurnitureSim: 25–31 mm deep, 1.6–2 turns engaged at its pitch).
    """

    name: str
    male: str
    female: str
    mouth: tuple[float, float, float]
    axis: tuple[float, float, float]
    tip: float
    seat_depth: float
    tip_first: str = "-z"
    pitch: float = FURNITURE_PITCH
    max_tilt_deg: float = 10.0  # capture: the male's axis within this of the bore's
    max_offset: float = 0.003  # capture: the tip within this of the bore's axis, m
    release_angle: float = 0.02  # rad from the thread's start: turned back this far and on, the part is free
    friction: float = 0.02  # N·m of dry friction on the turn: a released part does not spin back out
    damping: float = 0.002  # N·m·s per rad

    def __post_init__(self):
        if self.tip_first not in _TIP_SIGN:
            raise ValueError(f"thread {self.name!r}: tip_first must be one of {', '.join(_TIP_SIGN)}")

    @property
    def inward_sign(self) -> float:
        """The sign of the male's z axis that goes into the hole."""
        return _TIP_SIGN[self.tip_first]

    @cached_property
    def cos_max_tilt(self) -> float:
        return float(np.cos(np.deg2rad(self.max_tilt_deg)))

    @property
    def turns(self) -> float:
        """Turns from the mouth to seated, along the helix."""
        return self.seat_depth / self.pitch

    def depth_at(self, hinge: float) -> float:
        return self.pitch * hinge / (2 * np.pi)


def _frame_quat(axis) -> np.ndarray:
    """A quaternion whose frame has +z along `axis` (the carrier's and the mouth site's frame)."""
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    x = perpendicular(z)
    return quat_wxyz(make_pose(np.zeros(3), np.column_stack([x, np.cross(z, x), z])))


class Threads:
    """The threads of one task: `build` adds them to the spec, `bind` finds them in the compiled model,
    `step` captures and releases parts after every physics step."""

    def __init__(self, threads: list[Thread]):
        names = [t.name for t in threads]
        if len(set(names)) != len(names):
            raise ValueError(f"thread names must be unique, got {names}")
        self.threads = list(threads)
        self._ids: list[dict[str, int]] | None = None

    def build(self, spec: mujoco.MjSpec) -> None:
        import mujoco

        angle_unit = 180.0 / np.pi if spec.compiler.degree else 1.0  # the spec's unit for the hinge range
        for t in self.threads:
            female = spec.body(PART_PREFIX + t.female)
            if female is None:
                raise ValueError(f"thread {t.name!r}: no part {t.female!r} in the model")
            quat = _frame_quat(t.axis)
            female.add_site(name=f"{t.name}/mouth", pos=list(t.mouth), quat=list(quat), size=[0.002, 0, 0])
            carrier = female.add_body(name=f"{t.name}/carrier", pos=list(t.mouth), quat=list(quat))
            carrier.mass, carrier.inertia, carrier.gravcomp = CARRIER_MASS, [1e-6, 1e-6, 1e-6], 1.0
            carrier.add_joint(
                name=f"{t.name}/slide",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=[0, 0, 1],
                range=[0.0, t.seat_depth],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                solref_limit=list(THREAD_SOLREF),
                solimp_limit=list(THREAD_SOLIMP),
            )
            carrier.add_joint(
                name=f"{t.name}/hinge",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 0, 1],
                range=[0.0, 2 * np.pi * t.turns * angle_unit],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                frictionloss=t.friction,
                damping=t.damping,
                armature=HINGE_ARMATURE,
                solref_limit=list(THREAD_SOLREF),
                solimp_limit=list(THREAD_SOLIMP),
            )
            # The carrier seen from the male: its origin at the male's tip, its z along the male's inward
            # axis (−z: a half turn about x; +z: the male's own frame), so the male's x is the hinge angle.
            weld = np.zeros(mujoco.mjNEQDATA)
            weld[3:6] = (0.0, 0.0, t.inward_sign * t.tip)
            weld[6:10] = (0.0, 1.0, 0.0, 0.0) if t.inward_sign < 0 else (1.0, 0.0, 0.0, 0.0)
            weld[10] = 1.0
            spec.add_equality(
                name=f"{t.name}/weld",
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                name1=PART_PREFIX + t.male,
                name2=f"{t.name}/carrier",
                data=weld,
                active=False,
                solref=list(THREAD_SOLREF),
                solimp=list(THREAD_SOLIMP),
            )
            coupling = np.zeros(mujoco.mjNEQDATA)
            coupling[1] = t.pitch / (2 * np.pi)
            spec.add_equality(
                name=f"{t.name}/helix",
                type=mujoco.mjtEq.mjEQ_JOINT,
                objtype=mujoco.mjtObj.mjOBJ_JOINT,
                name1=f"{t.name}/slide",
                name2=f"{t.name}/hinge",
                data=coupling,
                active=False,
                solref=list(THREAD_SOLREF),
                solimp=list(THREAD_SOLIMP),
            )

    def bind(self, model: mujoco.MjModel) -> None:
        ids = []
        for t in self.threads:
            slide, hinge = model.joint(f"{t.name}/slide"), model.joint(f"{t.name}/hinge")
            ids.append(
                {
                    "male": model.body(PART_PREFIX + t.male).id,
                    "male_v": int(model.jnt_dofadr[model.body(PART_PREFIX + t.male).jntadr[0]]),
                    "mouth": model.site(f"{t.name}/mouth").id,
                    "weld": model.equality(f"{t.name}/weld").id,
                    "helix": model.equality(f"{t.name}/helix").id,
                    "slide_q": int(slide.qposadr[0]),
                    "hinge_q": int(hinge.qposadr[0]),
                    "slide_v": int(slide.dofadr[0]),
                    "hinge_v": int(hinge.dofadr[0]),
                }
            )
        self._ids = ids

    def engaged(self, data: mujoco.MjData) -> list[bool]:
        """One flag per thread: whether its male part is held by the thread now."""
        return [bool(data.eq_active[i["weld"]]) for i in self._bound()]

    def turned(self, data: mujoco.MjData) -> list[float]:
        """One figure per thread: turns screwed in from the thread's start (0 when not engaged)."""
        return [
            float(data.qpos[i["hinge_q"]]) / (2 * np.pi) if data.eq_active[i["weld"]] else 0.0
            for i in self._bound()
        ]

    def to_go(self, data: mujoco.MjData) -> list[float | None]:
        """One figure per thread: rad still to turn until seated (None when not engaged)."""
        return [
            2 * np.pi * t.turns - float(data.qpos[i["hinge_q"]]) if data.eq_active[i["weld"]] else None
            for t, i in zip(self.threads, self._bound(), strict=True)
        ]

    def joins(self, male: str, female: str) -> bool:
        """Whether any of the threads screws `male` into `female`."""
        return any((t.male, t.female) == (male, female) for t in self.threads)

    def joining(self, data: mujoco.MjData, male: str, female: str) -> list[tuple[Thread, float | None]]:
        """The threads of `male` into `female`, each with its `to_go`."""
        return [
            (t, go)
            for t, go in zip(self.threads, self.to_go(data), strict=True)
            if (t.male, t.female) == (male, female)
        ]

    def seated(self, data: mujoco.MjData, male: str, female: str) -> bool | None:
        """Whether a thread holds `male` screwed home in `female` (within `SEAT_TOLERANCE`); None when
        no thread joins the two parts."""
        joins = self.joining(data, male, female)
        if not joins:
            return None
        return any(go is not None and go <= SEAT_TOLERANCE for _, go in joins)

    def step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        import mujoco

        changed = False
        for t, i in zip(self.threads, self._bound(), strict=True):
            if data.eq_active[i["weld"]]:
                # Back at the thread's start and still turned outwards: the constraints (the hinge's
                # limit and friction) push back on the hinge, so the thread lets go.
                held_back = data.qfrc_constraint[i["hinge_v"]] > RELEASE_TORQUE_SHARE * t.friction
                if data.qpos[i["hinge_q"]] < t.release_angle and held_back:
                    data.eq_active[i["weld"]] = data.eq_active[i["helix"]] = 0
                    changed = True
                continue
            if not self._aligned(t, i, data):
                continue
            angle = self._capture_angle(t, i, data)
            if angle is not None:
                data.qpos[i["hinge_q"]] = angle
                data.qpos[i["slide_q"]] = t.depth_at(angle)
                data.qvel[i["hinge_v"]] = data.qvel[i["slide_v"]] = 0.0
                data.qvel[i["male_v"] : i["male_v"] + 6] = (
                    0.0  # the thread's crest stops it: an inelastic catch
                )
                data.eq_active[i["weld"]] = data.eq_active[i["helix"]] = 1
                changed = True
        if changed:
            mujoco.mj_forward(model, data)

    @staticmethod
    def _aligned(t: Thread, i: dict[str, int], data: mujoco.MjData) -> bool:
        """Whether the male's inward axis lies within `max_tilt_deg` of the bore's: the capture's first
        test, on scalars (it runs every substep for every free thread, and mostly fails)."""
        male, bore = data.xmat[i["male"]], data.site_xmat[i["mouth"]]  # row-major 3x3: z axis at 2, 5, 8
        cosine = male[2] * bore[2] + male[5] * bore[5] + male[8] * bore[8]
        return t.inward_sign * cosine >= t.cos_max_tilt

    def _capture_angle(self, t: Thread, i: dict[str, int], data: mujoco.MjData) -> float | None:
        """The hinge angle at which the thread meets the aligned, free male part now, or None if it
        does not."""
        mouth = data.site_xpos[i["mouth"]]
        frame = data.site_xmat[i["mouth"]].reshape(3, 3)  # columns: the bore's x, y and axis (inward)
        male = data.xmat[i["male"]].reshape(3, 3)
        inward = t.inward_sign * male[:, 2]  # the male goes in tip first
        tip = data.xpos[i["male"]] + t.tip * inward - mouth
        depth = tip @ frame[:, 2]
        if np.linalg.norm(tip - depth * frame[:, 2]) > t.max_offset:
            return None
        # The male's x axis in the bore's xy plane: the angle the weld will hold it at.
        x = frame.T @ male[:, 0]
        angle = float(np.arctan2(x[1], x[0]) % (2 * np.pi))
        return angle if depth >= t.depth_at(angle) else None

    def _bound(self) -> list[dict[str, int]]:
        if self._ids is None:
            raise RuntimeError("Threads.bind(model) must be called after the model is compiled")
        return self._ids
