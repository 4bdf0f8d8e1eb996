"""`PickAndInsertExpert`: the phases in order, planned up front and refined from what the hand holds.

`reset` plans the whole episode — grasp, carry, insert, release — so that an infeasible initial state
raises `PlanningFailed` before a single frame is recorded. Two stages are planned again when reached:
after the lift the carry (from the measured grasp), and over the parent the alignment of the
insertion (it shifts again while it is turned upright); each keeps the earlier plan when re-planning
fails.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert import align, carry, grasp, screw
from lerobot_juicer.datagen.experts.pick_and_insert.workspace import (
    ExpertConfig,
    Plan,
    Tools,
    Workspace,
    stack,
)
from lerobot_juicer.datagen.experts.primitives.collision import HeldPart
from lerobot_juicer.datagen.experts.primitives.grasp import FeasibleGrasp, feasible_grasps
from lerobot_juicer.datagen.recording.episode import PlanningFailed

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv


class PickAndInsertExpert:
    """Grasp the child part of an assembly and insert it into its parent (the `Expert` protocol)."""

    def __init__(self, config: ExpertConfig | None = None):
        self.config = config or ExpertConfig()
        self.planning_time = 0.0  # s spent planning in the last episode (benchmarks report it)
        self._tools: tuple[Any, Tools] | None = None  # (env model key, tools built on that model)
        self._queue: list[np.ndarray] = []
        self._stages: list[Callable[[], list[np.ndarray]]] = []  # later segments, planned when reached
        self._plan: Plan | None = None
        self.ws: Workspace | None = None

    @property
    def ik(self):
        """The IK the expert plans with: the env's façade on the arm the env simulates."""
        return self.ws.ik

    # ------------------------------------------------------------ Expert protocol
    def reset(self, env: JuicerEnv, rng: np.random.Generator) -> None:
        start = time.perf_counter()
        key = (id(env.model), env.robot.name)
        if self._tools is None or self._tools[0] != key:
            self._tools = (key, Tools.for_env(env, self.config))
        self.ws = Workspace(env, self.config, self._tools[1], rng)
        self._plan = self._plan_episode()
        self._queue = list(stack(self._plan.pick))
        # Each from what the hand measurably holds when it gets there: after the lift, at the pre-place.
        self._stages = [self._carry, self._align]
        self._twists = self._reinserts = 0
        # Only a part a thread joins is turned (the lamp's shade is set down and left).
        threads, assembly = env.task_impl.threads, self.ws.assembly
        if threads is not None and threads.joins(assembly.child, assembly.parent):
            self._stages.append(self._screw)
        self.planning_time = time.perf_counter() - start

    def act(self, observation: dict[str, Any]) -> np.ndarray | None:
        while not self._queue and self._stages:
            start = time.perf_counter()
            segments = self._stages.pop(0)()
            self._queue = list(stack(segments)) if segments else []
            self.planning_time += time.perf_counter() - start
        if not self._queue:
            return None
        real = self.ws.env.robot.to_real(self._queue.pop(0))
        return np.clip(real, self.ws.real_ranges[:, 0], self.ws.real_ranges[:, 1])

    # ------------------------------------------------------------ planning up front
    def _plan_episode(self) -> Plan:
        ws, cfg = self.ws, self.config
        q0 = ws.q_now()
        part = ws.assembly.child
        home = ws.env.robot.to_sim(np.asarray(ws.env.robot.home, float))[:-1]
        reasons, n_candidates, n_feasible = [], 0, 0
        for candidates, limit in grasp.grasp_groups(ws):
            n_candidates += len(candidates)
            feasible = feasible_grasps(
                candidates, ws.part_pose(part), ws.ik, ws.checker, [q0[:-1], home], cfg.grasp, limit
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

    def _plan_with_grasp(self, fg: FeasibleGrasp, q0: np.ndarray) -> Plan:
        ws = self.ws
        held = HeldPart(ws.assembly.child, fg.grasp.tcp_from_part)
        gripper_q = ws.held_gripper_q()
        # Cheap IK test of the placement first: most grasps of a lying leg cannot stand it up.
        placements = carry.placements(ws, held, gripper_q, fg.q_grasp)
        plan = grasp.plan_pick(ws, fg, q0)
        plan.place = carry.plan_carry(ws, plan.held, plan.pick[-1][-1, :-1], gripper_q, placements)
        return plan

    # ------------------------------------------------------------ stages planned when reached
    def _carry(self) -> list[np.ndarray]:
        return carry.replan_carry(self.ws, self._plan)

    def _align(self) -> list[np.ndarray]:
        """At the pre-place pose: the insertion re-aimed down to the first re-aim height; the planned
        insertion if no correction is reachable."""
        stage = self._plan.place
        segments = self._descend((align.preplace_height(stage), *self.config.reaim_heights))
        return stage.insertion if segments is None else segments

    def _screw(self) -> list[np.ndarray]:
        """Once the part is let go in its hole: a twist, and the next one scheduled, until its thread is
        home; nothing when no grasp turns it. A part the thread has not caught (let go leaning on the
        rim) is picked and inserted again, from where it lies, up to `ScrewConfig.max_reinserts` times."""
        caught = screw.caught_thread(self.ws)
        if caught is None:
            return self._reinsert()
        if screw.done(caught[1]) or self._twists >= self.config.screw.max_twists:
            return []
        self._twists += 1
        try:
            segments = screw.twist(self.ws, *caught)
        except PlanningFailed:
            return []
        self._stages.insert(0, self._screw)
        return segments

    def _reinsert(self) -> list[np.ndarray]:
        if self._reinserts >= self.config.screw.max_reinserts:
            return []
        self._reinserts += 1
        self.ws.checker.sync(self.ws.env.data)
        try:
            self._plan = self._plan_episode()
        except PlanningFailed:
            return []
        self._stages = [self._carry, self._align, self._screw]
        return self._plan.pick

    def _descend(self, heights: tuple[float, ...]) -> list[np.ndarray] | None:
        """One re-aimed step down (`align.descend`); the next height's step is scheduled to run on arrival."""
        segments = align.descend(self.ws, self._plan.place, heights)
        if segments is not None and len(heights) > 1:
            self._stages.insert(0, lambda: self._descend(heights[1:]) or [])
        return segments
