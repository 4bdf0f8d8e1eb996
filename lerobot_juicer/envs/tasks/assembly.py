"""Assembly tasks: parts whose relative pose, once released and at rest, says whether they are assembled.

A task lists its parts and `Assembly` pairs; the env, the success check, the reward (the share of
assemblies done), the state API and the experts' goals all work from those lists, so a new furniture
task is one more class.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lerobot_juicer.envs.tasks.base import PART_PREFIX, TASKS, Evaluation, Task, body_pose
from lerobot_juicer.envs.tasks.screw import Thread, Threads

if TYPE_CHECKING:
    import mujoco

    from lerobot_juicer.envs.env import JuicerEnv

# The part to pick starts this far from every other part (a finger fits beside it); a scatter that
# puts it closer is drawn again (see `JuicerEnv`'s layout draws).
PICK_ROOM = 0.008


class Symmetry(StrEnum):
    NONE = "none"
    AXIAL = "axial"  # any rotation about the part's z axis looks the same (a round leg)
    SQUARE = "square"  # quarter turns about z look the same (a square peg)
    CYLINDER = "cylinder"  # a plain round rod: any turn about z, and either end first
    ANY = "any"  # position only, any orientation (FurnitureSim's lamp hood); placed upright, any turn about z


@dataclass(frozen=True)
class Assembly:
    """`child` is assembled when its pose relative to `parent` is within tolerance of `rel_pos/rel_quat`,
    the robot no longer touches it (released, not pushed) and it is at rest.

    Pose thresholds default to FurnitureSim's: 5 mm per axis and a rotation cosine of at least 0.94. At
    rest means linear speed at most `rest_speed` (m/s) and angular speed at most `rest_spin` (rad/s): a
    part settled in its parent jitters below 1 mm/s and 0.03 rad/s, one still dropping after release
    moves at several cm/s. An assembly with `after` (the child of an earlier assembly) counts only once
    that one does, as FurnitureSim's lamp hood counts only over a screwed bulb.
    """

    child: str
    parent: str
    rel_pos: tuple[float, float, float]
    rel_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    symmetry: Symmetry = Symmetry.NONE
    pos_tol: float = 0.005
    rot_cos_tol: float = 0.94
    rest_speed: float = 0.01
    rest_spin: float = 0.1
    after: str | None = None


class AssemblyTask(Task):
    """Base class: subclasses add their geometry in `build`, say where parts start in `initial_poses`
    and list the `assemblies` that make the task solved."""

    family: ClassVar[str] = "assembly"
    assemblies: ClassVar[list[Assembly]] = []
    # Added to `episode_seconds` with `screw=True`: the re-grasps that turn the parts home.
    screw_seconds: ClassVar[float] = 0.0

    @classmethod
    def time_limit(cls, screw: bool = False, **_options) -> float:
        """The episode's time limit (s) for these task options."""
        return cls.episode_seconds + (cls.screw_seconds if screw else 0.0)

    def __init__(self, clearance: float = 0.0015, screw: bool = False):
        if not 0.0 < clearance < 0.01:
            raise ValueError(f"clearance must be in (0, 0.01) m, got {clearance}")
        self.clearance = clearance
        earlier: list[str] = []
        for a in self.assemblies:
            if a.after is not None and a.after not in earlier:
                raise ValueError(
                    f"{a.child} is assembled after {a.after!r}, which is not an earlier child: {earlier}"
                )
            earlier.append(a.child)
        threads = self.thread_specs() if screw else []
        if screw and not threads:
            screwed = [
                name
                for name, cls in TASKS.items()
                if issubclass(cls, AssemblyTask) and cls.thread_specs is not AssemblyTask.thread_specs
            ]
            raise ValueError(
                f"task {self.name!r} has no screw threads (--env.screw=true); tasks with threads: {', '.join(screwed)}"
            )
        self.threads = Threads(threads) if threads else None
        self.has_dynamics = self.threads is not None

    def thread_specs(self) -> list[Thread]:
        """The task's screw threads, used with `screw=True` (the parts then go in only as they are turned)."""
        return []

    def build_mechanisms(self, spec: mujoco.MjSpec) -> None:
        if self.threads is not None:
            self.threads.build(spec)

    def bind(self, model: mujoco.MjModel) -> None:
        if self.threads is not None:
            self.threads.bind(model)

    def after_substep(self, env: JuicerEnv) -> None:
        self.threads.step(env.model, env.data)  # only called when has_dynamics: there are threads

    def assembled(self, model: mujoco.MjModel, data: mujoco.MjData, robot_geoms: np.ndarray) -> list[bool]:
        """One flag per assembly, in order: the child in place, untouched by the geoms flagged in
        `robot_geoms` (a boolean mask over the model's geoms) and at rest."""
        flags: list[bool] = []
        # By child; an `after` names an earlier child (checked when the task is made).
        done: dict[str, bool] = {}
        for a in self.assemblies:
            ok = (
                (a.after is None or done[a.after])
                and in_place(model, data, a)
                and at_rest(model, data, a)
                and not touches(model, data, a.child, robot_geoms)
                and self.screwed_home(data, a)
            )
            flags.append(ok)
            done[a.child] = ok
        return flags

    def turned_deg(self, part: str, q: np.ndarray, q_ref: np.ndarray) -> float:
        """The turn between two orientations of `part` that the success rule of the assembly it is the child
        of would see: none for a position-only part (`Symmetry.ANY`)."""
        symmetry = next((a.symmetry for a in self.assemblies if a.child == part), Symmetry.NONE)
        cosine = rotation_cosine(np.asarray(q, float), np.asarray(q_ref, float), symmetry)
        return float(np.rad2deg(np.arccos(np.clip(cosine, -1.0, 1.0))))

    def screwed_home(self, data: mujoco.MjData, a: Assembly) -> bool:
        """A pair joined by threads is assembled only with a thread turned home; other pairs always pass."""
        seated = None if self.threads is None else self.threads.seated(data, a.child, a.parent)
        return seated is not False

    def evaluate(self, env: JuicerEnv) -> Evaluation:
        done = self.assembled(env.model, env.data, env.robot_geoms)
        n = len(done)
        return Evaluation(
            success=all(done),
            reward=sum(done) / n if n else 0.0,
            info={"parts_assembled": int(sum(done)), "n_assemblies": n},
        )

    def unmet(self, env: JuicerEnv) -> list[str]:
        """Each assembly's first unmet condition, in `assembled`'s order, with its measure."""
        reasons = []
        done = dict(
            zip(
                (a.child for a in self.assemblies),
                self.assembled(env.model, env.data, env.robot_geoms),
                strict=True,
            )
        )
        for a in self.assemblies:
            reason = unmet_condition(env.model, env.data, a, env.robot_geoms)
            if reason is None and a.after is not None and not done[a.after]:
                reason = (
                    f"{a.child} in place on {a.parent} but {a.after} is not assembled yet (it goes first)"
                )
            if reason is None and not self.screwed_home(env.data, a):
                to_go = [go for _, go in self.threads.joining(env.data, a.child, a.parent) if go is not None]
                reason = f"{a.child} in place on {a.parent} but not screwed home: " + (
                    f"{min(to_go) / (2 * np.pi):.2f} turns to go" if to_go else "its thread has not caught"
                )
            if reason is not None:
                reasons.append(reason)
        return reasons

    def describe(self, env: JuicerEnv) -> dict:
        done = self.assembled(env.model, env.data, env.robot_geoms)
        out = {
            "assemblies": [
                {"child": a.child, "parent": a.parent, "assembled": ok}
                for a, ok in zip(self.assemblies, done, strict=True)
            ]
        }
        if self.threads is not None:
            out["threads"] = [
                {"thread": t.name, "engaged": engaged, "turns": round(turns, 3)}
                for t, engaged, turns in zip(
                    self.threads.threads,
                    self.threads.engaged(env.data),
                    self.threads.turned(env.data),
                    strict=True,
                )
            ]
        return out

    def layout_ok(self, env: JuicerEnv) -> bool:
        return self.pick_room(env.model, env.data) > PICK_ROOM

    def pick_room(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """Smallest gap between a part some assembly picks up and any other part."""
        import mujoco

        geoms = {
            p.name: np.flatnonzero(model.geom_bodyid == model.body(PART_PREFIX + p.name).id)
            for p in self.parts
        }
        fromto = np.zeros(6)
        gaps = [
            mujoco.mj_geomDistance(model, data, int(i), int(j), 2 * PICK_ROOM, fromto)
            for child in {a.child for a in self.assemblies}
            for other in set(geoms) - {child}
            for i in geoms[child]
            for j in geoms[other]
        ]
        return min(gaps, default=np.inf)


def relative_pose(
    model: mujoco.MjModel, data: mujoco.MjData, child: str, parent: str
) -> tuple[np.ndarray, np.ndarray]:
    """Child pose expressed in the parent's frame."""
    import mujoco

    pc, qc = body_pose(model, data, child)
    pp, qp = body_pose(model, data, parent)
    qp_inv = np.zeros(4)
    mujoco.mju_negQuat(qp_inv, qp)
    rel_pos = np.zeros(3)
    mujoco.mju_rotVecQuat(rel_pos, pc - pp, qp_inv)
    rel_quat = np.zeros(4)
    mujoco.mju_mulQuat(rel_quat, qp_inv, qc)
    return rel_pos, rel_quat


def rotation_cosine(q_actual: np.ndarray, q_target: np.ndarray, symmetry: Symmetry) -> float:
    """Cosine of the rotation angle between two orientations, after discounting the part's symmetry."""
    import mujoco

    ra, rt = np.zeros(9), np.zeros(9)
    mujoco.mju_quat2Mat(ra, q_actual)
    mujoco.mju_quat2Mat(rt, q_target)
    ra, rt = ra.reshape(3, 3), rt.reshape(3, 3)
    if symmetry is Symmetry.AXIAL:
        return float(ra[:, 2] @ rt[:, 2])
    if symmetry is Symmetry.CYLINDER:
        return float(abs(ra[:, 2] @ rt[:, 2]))
    if symmetry is Symmetry.ANY:
        return 1.0
    candidates = [0.0] if symmetry is Symmetry.NONE else [0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi]
    best = -1.0
    for yaw in candidates:
        c, s = np.cos(yaw), np.sin(yaw)
        rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        err = (rt @ rz).T @ ra
        best = max(best, (np.trace(err) - 1.0) / 2.0)
    return float(best)


def in_place(model: mujoco.MjModel, data: mujoco.MjData, a: Assembly) -> bool:
    """The child's pose relative to its parent is within the assembly's position and rotation tolerance."""
    rel_pos, rel_quat = relative_pose(model, data, a.child, a.parent)
    if np.any(np.abs(rel_pos - np.asarray(a.rel_pos)) > a.pos_tol):
        return False
    return rotation_cosine(rel_quat, np.asarray(a.rel_quat, float), a.symmetry) >= a.rot_cos_tol


def unmet_condition(
    model: mujoco.MjModel, data: mujoco.MjData, a: Assembly, robot_geoms: np.ndarray
) -> str | None:
    """Why `a` is not assembled ("peg not in place on hole_block: 4.1 cm off"), or None when it is."""
    rel_pos, rel_quat = relative_pose(model, data, a.child, a.parent)
    offset = np.abs(rel_pos - np.asarray(a.rel_pos))
    if np.any(offset > a.pos_tol):
        return (
            f"{a.child} not in place on {a.parent}: {100 * np.linalg.norm(offset):.1f} cm from its assembled "
            f"position (tolerance {1000 * a.pos_tol:.0f} mm per axis)"
        )
    cosine = rotation_cosine(rel_quat, np.asarray(a.rel_quat, float), a.symmetry)
    if cosine < a.rot_cos_tol:
        angle = np.rad2deg(np.arccos(np.clip(cosine, -1.0, 1.0)))
        return f"{a.child} in place on {a.parent} but turned {angle:.0f} deg (cosine {cosine:.2f} < {a.rot_cos_tol})"
    if not at_rest(model, data, a):
        return f"{a.child} in place on {a.parent} but still moving"
    if touches(model, data, a.child, robot_geoms):
        return f"{a.child} in place on {a.parent} but still touched by the robot (not released)"
    return None


def at_rest(model: mujoco.MjModel, data: mujoco.MjData, a: Assembly) -> bool:
    """The child's free joint moves slower than the assembly's rest speeds (a part without one is at rest)."""
    joint = model.body(PART_PREFIX + a.child).jntadr[0]
    if joint < 0:
        return True
    dof = model.jnt_dofadr[joint]
    velocity = data.qvel[dof : dof + 6]  # free joint: linear (world frame), then angular (body frame)
    return bool(np.linalg.norm(velocity[:3]) <= a.rest_speed and np.linalg.norm(velocity[3:]) <= a.rest_spin)


def touches(model: mujoco.MjModel, data: mujoco.MjData, part: str, geoms: np.ndarray) -> bool:
    """Whether any geom flagged in the boolean mask `geoms` is in contact with `part` (its body tree)."""
    root = model.body(PART_PREFIX + part).id
    ncon = data.ncon
    if ncon == 0:
        return False
    g1, g2 = data.contact.geom1[:ncon], data.contact.geom2[:ncon]
    on_part1 = model.body_rootid[model.geom_bodyid[g1]] == root
    on_part2 = model.body_rootid[model.geom_bodyid[g2]] == root
    return bool(np.any((on_part1 & geoms[g2]) | (on_part2 & geoms[g1])))
