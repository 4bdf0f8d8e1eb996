"""Scripted experts composed from the 6-DoF primitives, one registry entry per task.

Every built-in task is "pick the child part of an assembly and insert it into its parent", so one
expert class does the work and the registry holds each task's settings (a lying leg is grasped
across its diameter, deep at its axis; a standing peg from above). The expert plans the whole
episode in `reset` — grasp choice, free-space moves (OMPL), straight Cartesian approach, grasp,
lift, transport, insertion, release — so that infeasible initial states raise `PlanningFailed`
before a single frame is recorded. Once the part is lifted it re-plans the rest from the measured
grasp (a part shifts a little as the jaws close), and above the parent it re-aims the insertion (it
shifts again while it is turned upright), keeping the earlier plan whenever re-planning fails.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import CollisionChecker, CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.geometry import RayCaster, part_mesh
from lerobot_juicer.datagen.experts.primitives.grasp import (
    GRIPPER_CLOSED,
    GRIPPER_OPEN,
    FeasibleGrasp,
    GraspConfig,
    canonical_order,
    feasible_grasps,
    grasp_candidates,
    gripper_opening,
    spun_into_arm_plane,
)
from lerobot_juicer.datagen.experts.primitives.motions import (
    ArmIK,
    CartesianConfig,
    IKConfig,
    cartesian_segment,
    gripper_segment,
    hold,
    with_gripper,
)
from lerobot_juicer.datagen.experts.primitives.placement import (
    Placement,
    PlacementConfig,
    feasible_placements,
    reaimed_placement,
)
from lerobot_juicer.datagen.experts.primitives.planner import (
    JointPlanner,
    PlannerConfig,
    TimingConfig,
    first_invalid,
    time_parametrize,
)
from lerobot_juicer.datagen.recording.episode import Expert, PlanningFailed
from lerobot_juicer.envs.tasks.base import Symmetry
from lerobot_juicer.transforms import invert, make_pose, pose_distance, pose_from_quat

if TYPE_CHECKING:
    from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv


@dataclass(frozen=True)
class ExpertConfig:
    """Everything a pick-and-insert expert needs; tasks override the parts that differ."""

    grasp: GraspConfig = GraspConfig()
    placement: PlacementConfig = PlacementConfig()
    planner: PlannerConfig = PlannerConfig()
    timing: TimingConfig = TimingConfig()
    approach: CartesianConfig = CartesianConfig(linear_speed=0.06)
    insertion: CartesianConfig = CartesianConfig(linear_speed=0.03)
    ik: IKConfig = IKConfig()
    assembly: int = 0  # which of the task's assemblies to perform
    noise: float = 0.0  # rad: amplitude of smooth detours added to free-space moves (diversity)
    # canonical: the grasp a demonstrator would take (straight down, least wrist turn), the same every
    # episode, for demonstrations a policy learns from; random: any feasible grasp, for diverse exploration.
    grasp_choice: str = "canonical"
    max_grasps: int = 6  # feasible grasps tried before giving up on an initial state
    lift_height: float = 0.05  # m, straight up after closing
    retreat_distance: float = 0.05  # m back along the approach after releasing
    gripper_steps: int = 15
    settle_steps: int = 8
    replan_tolerance: tuple[float, float] = (0.002, np.deg2rad(3.0))  # grasp drift that triggers a re-plan
    # m above the place pose where the insertion stops to measure the grasp and re-aim, nearest last: for
    # a part that keeps turning in the jaws while it is lowered (a leg held across its diameter).
    reaim_heights: tuple[float, ...] = ()


@dataclass
class PlaceStage:
    """Transport to above the parent, then the insertion: apart, so the insertion can be re-aimed."""

    transit: np.ndarray
    insertion: list[np.ndarray]
    placement: Placement
    held: HeldPart


@dataclass
class Plan:
    """Joint targets (sim units, all motors) of an episode: the pick, then the place stage."""

    pick: list[np.ndarray]
    held: HeldPart
    place: PlaceStage | None = None


def _stack(segments: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(segments, axis=0)


def _backoff_direction(tcp_place: np.ndarray, tcp_pre: np.ndarray) -> np.ndarray:
    """Unit vector from a place pose to its pre-place pose: the way the part comes out of its parent."""
    offset = tcp_pre[:3, 3] - tcp_place[:3, 3]
    return offset / (np.linalg.norm(offset) or 1.0)


class PickAndInsertExpert:
    """Grasp the child part of an assembly and insert it into its parent (the `Expert` protocol)."""

    def __init__(self, config: ExpertConfig = ExpertConfig()):
        self.config = config
        self.planning_time = 0.0  # s spent planning in the last episode (benchmarks report it)
        self._env: JuicerAssemblyEnv | None = None
        self._cache: dict[Any, Any] = {}
        self._queue: list[np.ndarray] = []
        self._stages: list[Callable[[], list[np.ndarray]]] = []  # later segments, planned when reached
        self._plan: Plan | None = None

    # ------------------------------------------------------------ Expert protocol
    def reset(self, env: JuicerAssemblyEnv, rng: np.random.Generator) -> None:
        start = time.perf_counter()
        self._env, self._rng = env, rng  # grasp sampling
        # Planner seeds and noise each draw from a child stream of their own: noise on or off leaves the
        # grasps and the plans of a seed as they were.
        self._plan_rng, self._noise_rng = rng.spawn(2)
        self._setup(env)
        self._plan = self._plan_episode(rng)
        self._queue = list(_stack(self._plan.pick))
        # Each from what the hand measurably holds when it gets there: after the lift, at the pre-place.
        self._stages = [self._replan_transport, self._reaim_insertion]
        self.planning_time = time.perf_counter() - start

    def act(self, observation: dict[str, Any]) -> np.ndarray | None:
        while not self._queue and self._stages:
            start = time.perf_counter()
            self._queue = list(_stack(self._stages.pop(0)()))
            self.planning_time += time.perf_counter() - start
        if not self._queue:
            return None
        real = self._env.robot.to_real(self._queue.pop(0))
        return np.clip(real, self._real_ranges[:, 0], self._real_ranges[:, 1])

    # ------------------------------------------------------------ set-up
    def _setup(self, env: JuicerAssemblyEnv) -> None:
        key = (id(env.model), env.robot.name)
        if self._cache.get("key") != key:
            assembly = env.task_impl.assemblies[self.config.assembly]
            self._cache = {
                "key": key,
                "ik": ArmIK(env.robot, self.config.ik),
                "checker": CollisionChecker(env.model, env.robot),
                "caster": RayCaster(part_mesh(env.model, assembly.child)),
            }
        self.ik: ArmIK = self._cache["ik"]
        self.checker: CollisionChecker = self._cache["checker"]
        self.caster: RayCaster = self._cache["caster"]
        self.assembly = env.task_impl.assemblies[self.config.assembly]
        self.checker.sync(env.data)
        ranges = env.robot.sim_ranges[:-1]
        self.bounds = ranges.copy()
        self._real_ranges = env.robot.real_ranges
        self.g_open = gripper_opening(env.robot, GRIPPER_OPEN[env.robot.gripper.kind])
        self.g_closed = gripper_opening(env.robot, GRIPPER_CLOSED)

    def _part_pose(self, part: str) -> np.ndarray:
        pos, quat = self._env.part_poses()[part]
        return pose_from_quat(pos, quat)

    def _q_now(self) -> np.ndarray:
        return self._env.data.qpos[self._env._qadr].copy()

    # ------------------------------------------------------------ planning
    def _plan_episode(self, rng: np.random.Generator) -> Plan:
        cfg = self.config
        q0 = self._q_now()
        part = self.assembly.child
        home = self._env.robot.to_sim(np.asarray(self._env.robot.home, float))[:-1]
        reasons, n_candidates, n_feasible = [], 0, 0
        for candidates, limit in self._grasp_groups(rng):
            n_candidates += len(candidates)
            feasible = feasible_grasps(
                candidates, self._part_pose(part), self.ik, self.checker, [q0[:-1], home], cfg.grasp, limit
            )
            n_feasible += len(feasible)
            for fg in feasible:
                try:
                    return self._plan_with_grasp(fg, q0)
                except PlanningFailed as err:
                    reasons.append(str(err))
        raise PlanningFailed(
            f"no plan for {part!r}: {n_candidates} grasp candidates, {n_feasible} reachable"
            + (f"; last failure: {reasons[-1]}" if reasons else "")
        )

    def _grasp_groups(self, rng: np.random.Generator) -> list[tuple[list, int]]:
        """Grasp candidates in the order they are tried, each group with how many feasible ones to try.

        canonical: first the person's grasp (one depth and setback, the middle of their ranges, sorted by
        `canonical_order`); when the scene rules it out (the Panda often cannot insert the peg held that
        way), any sampled grasp, so a hard initial state still finds a plan. random: only the latter.
        """
        cfg = self.config
        part = self.assembly.child
        world_from_part = self._part_pose(part)
        round_part = self.assembly.symmetry in (Symmetry.AXIAL, Symmetry.CYLINDER)

        def sample(grasp_cfg: GraspConfig) -> list:
            candidates = grasp_candidates(self.caster, part, self._env.robot, rng, grasp_cfg)
            if round_part and len(self._env.robot.joints) < 6:
                return spun_into_arm_plane(candidates, world_from_part)
            return candidates

        groups = []
        if cfg.grasp_choice == "canonical":
            tcp = self._env.data.site("robot/tcp")
            habit = replace(
                cfg.grasp,
                depth=(float(np.mean(cfg.grasp.depth)),) * 2,
                tcp_setback=(float(np.mean(cfg.grasp.tcp_setback)),) * 2,
            )
            candidates = canonical_order(
                sample(habit),
                world_from_part,
                tcp.xmat.reshape(3, 3),
                self._env.robot.gripper.finger_length,
            )
            groups.append((candidates, 2))
        groups.append((sample(cfg.grasp), cfg.max_grasps))
        return groups

    def _plan_with_grasp(self, fg: FeasibleGrasp, q0: np.ndarray) -> Plan:
        held = HeldPart(self.assembly.child, fg.grasp.tcp_from_part)
        gripper_q = self._held_gripper_q(fg)
        # Cheap IK test of the placement first: most grasps of a lying leg cannot stand it up.
        placements = self._placements(held, gripper_q, fg.q_grasp)
        plan = self._plan_pick(fg, q0)
        plan.place = self._plan_place(plan.held, plan.pick[-1][-1, :-1], gripper_q, placements)
        return plan

    def _held_gripper_q(self, fg: FeasibleGrasp) -> float:
        """Nominal gripper joint value with the part between the jaws, for collision checks in transit."""
        return max(self.g_closed, min(self.g_open, self.g_closed + 0.5 * (self.g_open - self.g_closed)))

    def _free_move(self, q_from: np.ndarray, q_to: np.ndarray, gripper: float, query: CollisionQuery):
        """Planned, time-parametrised, optionally perturbed free-space move (arm joints only)."""

        def valid(q):
            return self.checker.is_valid(np.append(q, gripper), query)

        planner = JointPlanner(
            self.bounds, valid, replace(self.config.planner, seed=int(self._plan_rng.integers(2**31)))
        )
        path = planner.plan(q_from, q_to).path
        timed = time_parametrize(path, self.config.timing)
        if self.config.noise > 0 and len(timed) > 2:
            bump = np.sin(np.linspace(0.0, np.pi, len(timed)))[:, None]
            noisy = timed + bump * self._noise_rng.normal(0.0, self.config.noise, timed.shape[1])
            noisy = np.clip(noisy, self.bounds[:, 0], self.bounds[:, 1])
            if first_invalid(noisy, valid, self.config.planner.check_step) is None:
                timed = noisy
        return with_gripper(timed, gripper)

    def _plan_pick(self, fg: FeasibleGrasp, q0: np.ndarray) -> Plan:
        cfg = self.config
        world_from_part = self._part_pose(fg.grasp.part)
        open_at_start = gripper_segment(q0[:-1], q0[-1], self.g_open, cfg.gripper_steps)
        transit = self._free_move(q0[:-1], fg.q_pregrasp, self.g_open, CollisionQuery())
        target = fg.grasp.tcp_target(world_from_part)
        approach = cartesian_segment(self.ik, fg.q_pregrasp, target, cfg.approach)
        q_grasp = approach[-1]
        close = gripper_segment(q_grasp, self.g_open, self.g_closed, cfg.gripper_steps)
        lifted = target.copy()
        lifted[:3, 3] += [0.0, 0.0, cfg.lift_height]
        lift = cartesian_segment(self.ik, q_grasp, lifted, cfg.approach, start=target)
        held = HeldPart(fg.grasp.part, fg.grasp.tcp_from_part)
        if first_invalid(lift[cfg.settle_steps :], self._carry_valid(held, self._held_gripper_q(fg)), 1.0):
            raise PlanningFailed("lift collides")
        pick = [
            open_at_start,
            transit,
            with_gripper(approach, self.g_open),
            hold(np.append(q_grasp, self.g_open), cfg.settle_steps),
            close,
            hold(np.append(q_grasp, self.g_closed), cfg.settle_steps),
            with_gripper(lift, self.g_closed),
        ]
        return Plan(pick=pick, held=held)

    def _carry_valid(self, held: HeldPart, gripper: float) -> Callable[[np.ndarray], bool]:
        query = CollisionQuery(held)
        return lambda q: self.checker.is_valid(np.append(q, gripper), query)

    def _placements(self, held: HeldPart, gripper_q: float, q_seed: np.ndarray) -> list:
        """Reachable, collision-free placements of the held part in its parent, IK seeded at `q_seed`.

        Raises:
            PlanningFailed: there is none.
        """
        placements = feasible_placements(
            self.assembly,
            self._part_pose(self.assembly.parent),
            held,
            gripper_q,
            self.ik,
            self.checker,
            [q_seed],
            self.config.placement,
        )
        if not placements:
            raise PlanningFailed("no reachable, collision-free placement")
        return placements

    def _plan_place(
        self, held: HeldPart, q_from: np.ndarray, gripper_q: float, placements: list | None = None
    ) -> PlaceStage:
        if placements is None:
            placements = self._placements(held, gripper_q, q_from)
        last: PlanningFailed | None = None
        for pl in placements[:3]:
            try:
                transit = self._free_move(q_from, pl.q_preplace, gripper_q, CollisionQuery(held))
                insertion = self._insertion(pl.q_preplace, pl.tcp_preplace, pl.tcp_place)
            except PlanningFailed as err:
                last = err
                continue
            transit[:, -1] = self.g_closed  # the command stays closed; `gripper_q` only shaped the checks
            return PlaceStage(transit, insertion, pl, held)
        raise last or PlanningFailed("placement failed")

    def _insertion(self, q_pre: np.ndarray, tcp_pre: np.ndarray, tcp_place: np.ndarray) -> list[np.ndarray]:
        """Straight in along the insertion axis, settle, release, and back out along the approach."""
        cfg = self.config
        insert = cartesian_segment(self.ik, q_pre, tcp_place, cfg.insertion, start=tcp_pre)
        q_place = insert[-1]
        release = gripper_segment(q_place, self.g_closed, self.g_open, cfg.gripper_steps)
        retreat = self._retreat(q_place, tcp_place, tcp_pre)
        return [
            with_gripper(insert, self.g_closed),
            hold(np.append(q_place, self.g_closed), cfg.settle_steps),
            release,
            with_gripper(retreat, self.g_open),
        ]

    def _retreat(self, q_place: np.ndarray, tcp_place: np.ndarray, tcp_pre: np.ndarray) -> np.ndarray:
        """Back out of the released part: along the approach, else straight back up the insertion axis;
        the full retreat distance, else half of it.

        A 5-DoF hand pitched down over the parent often cannot back off the full distance along its
        approach (that drives the wrist into the base), and one pointing straight down runs out of reach
        a few centimetres up (the SO-101 over the peg's hole); the part is already released, so any way
        out that clears the fingers will do, and a plan should not be lost for it.

        Raises:
            PlanningFailed: no way out is reachable.
        """
        cfg = self.config
        last: PlanningFailed | None = None
        for distance in (cfg.retreat_distance, cfg.retreat_distance / 2):
            for away in (-tcp_place[:3, 2], _backoff_direction(tcp_place, tcp_pre)):
                back = make_pose(tcp_place[:3, 3] + away * distance, tcp_place[:3, :3])
                try:
                    return cartesian_segment(self.ik, q_place, back, cfg.approach, start=tcp_place)
                except PlanningFailed as err:
                    last = err
        raise last

    def _measured_grasp(self, part: str) -> np.ndarray:
        """Where the part really sits in the hand (tcp_from_part), from the simulation."""
        tcp = self._env.data.site("robot/tcp")
        return invert(make_pose(tcp.xpos, tcp.xmat.reshape(3, 3))) @ self._part_pose(part)

    def _drifted(self, measured: np.ndarray, planned: np.ndarray) -> bool:
        dp, dr = pose_distance(measured, planned)
        return dp > self.config.replan_tolerance[0] or dr > self.config.replan_tolerance[1]

    def _replan_transport(self) -> list[np.ndarray]:
        """Re-plan transport and insertion from the grasp measured after the lift; keep the plan on failure."""
        plan = self._plan
        self.checker.sync(self._env.data)
        measured = self._measured_grasp(plan.held.name)
        if self._drifted(measured, plan.held.tcp_from_part):
            q = self._q_now()
            with contextlib.suppress(PlanningFailed):  # the first plan stands
                plan.place = self._plan_place(HeldPart(plan.held.name, measured), q[:-1], q[-1])
        return [plan.place.transit]

    def _reaim_insertion(self) -> list[np.ndarray]:
        """At the pre-place pose: correct the insertion for what slipped in transit, down to the first
        re-aim height; the planned insertion if no correction is reachable."""
        pl = self._plan.place.placement
        start = float(np.linalg.norm(pl.tcp_preplace[:3, 3] - pl.tcp_place[:3, 3]))
        segments = self._descend((start, *self.config.reaim_heights))
        return self._plan.place.insertion if segments is None else segments

    def _descend(self, heights: tuple[float, ...]) -> list[np.ndarray] | None:
        """From the hand's pose near `heights[0]` above the place: a straight move to the re-aimed pose at
        that height, then down to the next height (where this runs again), or in, release and back out.

        Re-aimed from the grasp measured now: first the full correction (the part upright again); a 5-DoF
        wrist often cannot turn the few degrees that takes low over the parent, so then the shift alone
        that puts the part's leading end over its goal, the tilt left for the parent's walls to take out.
        None when neither is reachable.
        """
        stage = self._plan.place
        measured = self._measured_grasp(stage.held.name)
        pl = stage.placement
        aims: list[tuple[np.ndarray, np.ndarray] | None] = [(pl.tcp_place, pl.tcp_preplace)]
        if self._drifted(measured, stage.held.tcp_from_part):
            upright = reaimed_placement(
                self.assembly,
                self._part_pose(self.assembly.parent),
                invert(measured),
                pl,
                self._env.robot,
                self.config.placement,
            )
            aims = [upright, self._shifted_placement(stage, measured)]
        cfg = self.config.insertion
        for aim in aims:
            if aim is None:
                continue
            place, pre = aim
            axis = _backoff_direction(place, pre)
            at = [make_pose(place[:3, 3] + h * axis, place[:3, :3]) for h in heights]
            try:
                correct = cartesian_segment(self.ik, self._q_now()[:-1], at[0], cfg)
                if len(heights) == 1:
                    rest = self._insertion(correct[-1], at[0], place)
                else:
                    rest = [
                        with_gripper(
                            cartesian_segment(self.ik, correct[-1], at[1], cfg, start=at[0]), self.g_closed
                        )
                    ]
            except PlanningFailed:
                continue
            if len(heights) > 1:
                self._stages.insert(0, lambda: self._descend(heights[1:]) or [])
            return [with_gripper(correct, self.g_closed), *rest]
        return None

    def _shifted_placement(self, stage: PlaceStage, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planned (place, pre-place) hand poses moved so the part's leading end meets its goal."""
        pl = stage.placement
        axis = _backoff_direction(pl.tcp_place, pl.tcp_preplace)
        planned_part = pl.tcp_place @ stage.held.tcp_from_part
        vertices = np.asarray(self.caster.mesh.vertices)
        height = vertices @ (planned_part[:3, :3].T @ axis)  # along the insertion axis, part frame
        tip = np.append(vertices[height <= height.min() + 1e-3].mean(axis=0), 1.0)
        shift = (planned_part @ tip - pl.tcp_place @ measured @ tip)[:3]
        place, pre = pl.tcp_place.copy(), pl.tcp_preplace.copy()
        place[:3, 3] += shift
        pre[:3, 3] += shift
        return place, pre


# ---------------------------------------------------------------- registry
GRASP_CHOICES = ("canonical", "random")
EXPERTS: dict[str, Callable[[ExpertConfig], Expert]] = {}
TASK_CONFIGS: dict[str, ExpertConfig] = {}


def register_expert(task: str, config: ExpertConfig = ExpertConfig()):
    """Decorator: `factory(config) -> Expert` becomes the expert of `task`, with its default config."""

    def wrap(factory: Callable[[ExpertConfig], Expert]) -> Callable[[ExpertConfig], Expert]:
        EXPERTS[task] = factory
        TASK_CONFIGS[task] = config
        return factory

    return wrap


# The standing peg: held near its top, so that the fingers stay above the hole's walls when it is in.
register_expert("peg_in_hole", ExpertConfig(grasp=GraspConfig(depth=(0.1, 0.25), tcp_setback=(0.15, 0.35))))(
    PickAndInsertExpert
)
# The lying leg: contacts at its axis height (deep), across the diameter; little approach tilt so the
# fingers straddle it from above; low so the fingertips stay clear of the table.
register_expert(
    "one_leg",
    ExpertConfig(
        grasp=GraspConfig(depth=(0.42, 0.5), max_tilt=np.deg2rad(45.0), n_points=2500),
        # Released with its foot inside the socket ring: the small arms cannot hold a leg upright low enough
        # to push it all the way down.
        placement=PlacementConfig(release_height=0.008),
        # Re-aimed with its foot just above the socket's rim: the leg turns a few degrees more in the jaws
        # on the way down from the pre-place pose, enough to land on the rim (SO-100 traces).
        reaim_heights=(0.01,),
        max_grasps=40,
    ),
)(PickAndInsertExpert)


def make_expert(task: str, noise: float = 0.0, **overrides: Any) -> Expert:
    """The registered expert of `task`; `noise` adds smooth detours, `overrides` replace config fields.

    Raises:
        ValueError: no expert is registered for `task`.
    """
    if task not in EXPERTS:
        raise ValueError(f"no expert for task {task!r}; choose one of: {', '.join(EXPERTS)}")
    choice = overrides.get("grasp_choice", "canonical")
    if choice not in GRASP_CHOICES:
        raise ValueError(f"unknown grasp_choice {choice!r}; choose one of: {', '.join(GRASP_CHOICES)}")
    return EXPERTS[task](replace(TASK_CONFIGS[task], noise=noise, **overrides))
