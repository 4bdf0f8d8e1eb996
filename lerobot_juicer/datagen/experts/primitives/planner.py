"""Joint-space motion planning with OMPL, and time-parametrisation of the resulting paths.

The planner knows nothing about MuJoCo: it takes joint bounds and a validity function, so that the
same code plans free-space moves, moves carrying a part (the validity function poses the part with
the hand) and synthetic test problems. The simplified path is re-checked densely (OMPL checks motions at
its own resolution), and failures raise `PlanningFailed` instead of returning a half path.

A seeded query is a function of its inputs and its seed: OMPL's random generators are reseeded before
every attempt, and planning and simplification stop after a fixed number of iterations, not after a
time. The time limits are only a safety cap against a hung query, far above what the budgets take.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from lerobot_juicer.datagen.recording.episode import PlanningFailed

ou.setLogLevel(ou.LogLevel.LOG_WARN)

# OMPL geometric planners by name: configs pick one without code changes.
PLANNERS: dict[str, Callable] = {
    "RRTConnect": og.RRTConnect,
    "RRT": og.RRT,
    "RRTstar": og.RRTstar,
    "AORRTC": og.AORRTC,
}


def _reseed(seed: int) -> None:
    """Fix the seeds of every OMPL random generator created from now on (OMPL refuses 0).

    OMPL draws each generator's seed from one global seed generator; `RNG.setSeed` reseeds it even
    after the first draw, when OMPL logs that generators *already made* keep their streams. A query
    makes all of its own (sampler, planner, simplifier) after this call, so it is silenced here.
    """
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(1 + seed % (2**31 - 2))
    finally:
        ou.setLogLevel(level)


def _budget(iterations: int, seconds: float):
    """Stops after `iterations` checks of the condition (one per planner iteration), or at the cap."""
    count = 0

    def spent() -> bool:
        nonlocal count
        count += 1
        return count > iterations

    return ob.plannerOrTerminationCondition(
        ob.PlannerTerminationCondition(spent), ob.timedPlannerTerminationCondition(seconds)
    )


@dataclass(frozen=True)
class PlannerConfig:
    """Limits of one planning query."""

    planner: str = "RRTConnect"
    # Planner iterations per solve attempt: the limit that decides a seeded result. RRTConnect solves
    # the experts' moves in tens to hundreds; an impossible query fails after this many.
    max_iterations: int = 5000
    attempts: int = 3  # fresh solves (each reseeded) before giving up; a second try often works
    # Condition checks of OMPL's shortcutting / smoothing; it converges well within this budget.
    simplify_iterations: int = 1000
    # Wall-clock safety caps (s): nothing may hang a data-generation worker. Far above the iteration
    # budgets' cost, so a seeded result never depends on the machine's load.
    time_limit: float = 30.0
    simplify_time: float = 10.0
    check_step: float = 0.01  # rad between validity checks along every edge (OMPL's and ours)
    seed: int | None = None  # seed of this query (attempt k uses seed + k); None: OMPL's own seeding

    def __post_init__(self):
        for name in ("max_iterations", "attempts", "simplify_iterations"):
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"PlannerConfig.{name} must be a positive integer, got {getattr(self, name)}"
                )


@dataclass(frozen=True)
class PlanResult:
    path: np.ndarray  # (n, d) waypoints from start to goal, simplified
    planning_time: float  # s, all attempts together


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """Waypoints no further apart than `step` in any joint, endpoints kept."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def first_invalid(path: np.ndarray, is_valid: Callable[[np.ndarray], bool], step: float) -> int | None:
    """Index into `densify(path, step)` of the first invalid configuration, or None if all are valid."""
    for i, q in enumerate(densify(path, step)):
        if not is_valid(q):
            return i
    return None


class JointPlanner:
    """RRT-family planning in a box of joint values under a validity function."""

    def __init__(self, bounds: np.ndarray, is_valid: Callable[[np.ndarray], bool], config: PlannerConfig):
        if config.planner not in PLANNERS:
            raise ValueError(f"unknown planner {config.planner!r}; choose one of: {', '.join(PLANNERS)}")
        self.bounds = np.asarray(bounds, float)
        self.is_valid = is_valid
        self.config = config
        self.dim = len(self.bounds)
        self.space = ob.RealVectorStateSpace(self.dim)
        rv_bounds = ob.RealVectorBounds(self.dim)
        for i, (lo, hi) in enumerate(self.bounds):
            rv_bounds.setLow(i, float(lo))
            rv_bounds.setHigh(i, float(hi))
        self.space.setBounds(rv_bounds)

    def _state(self, q: np.ndarray):
        state = self.space.allocState()
        for i, v in enumerate(q):
            state[i] = float(v)
        return state

    def _check(self, state) -> bool:
        return bool(self.is_valid(np.fromiter((state[i] for i in range(self.dim)), float, self.dim)))

    def plan(self, start: np.ndarray, goal: np.ndarray) -> PlanResult:
        """A collision-free path start → goal.

        Raises:
            PlanningFailed: start or goal invalid, or no path within `attempts × max_iterations`.
        """
        cfg = self.config
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        for name, q in (("start", start), ("goal", goal)):
            if np.any(q < self.bounds[:, 0] - 1e-9) or np.any(q > self.bounds[:, 1] + 1e-9):
                raise PlanningFailed(f"{name} configuration outside the joint bounds")
            if not self.is_valid(q):
                raise PlanningFailed(f"{name} configuration in collision")
        begin = time.perf_counter()
        if first_invalid(np.stack([start, goal]), self.is_valid, cfg.check_step) is None:
            return PlanResult(np.stack([start, goal]), time.perf_counter() - begin)
        for attempt in range(cfg.attempts):
            if cfg.seed is not None:
                _reseed(cfg.seed + attempt)
            path = self._solve_once(start, goal)
            if path is not None:
                return PlanResult(path, time.perf_counter() - begin)
        raise PlanningFailed(
            f"{cfg.planner} found no valid path in {cfg.attempts} × {cfg.max_iterations} iterations"
        )

    def _solve_once(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        cfg = self.config
        setup = og.SimpleSetup(self.space)
        setup.setStateValidityChecker(self._check)
        info = setup.getSpaceInformation()
        info.setStateValidityCheckingResolution(cfg.check_step / self.space.getMaximumExtent())
        setup.setPlanner(PLANNERS[cfg.planner](info))
        setup.setStartAndGoalStates(self._state(start), self._state(goal))
        solved = setup.solve(_budget(cfg.max_iterations, cfg.time_limit))
        if not solved or not setup.haveExactSolutionPath():
            return None
        setup.simplifySolution(_budget(cfg.simplify_iterations, cfg.simplify_time))
        geometric = setup.getSolutionPath()
        path = np.array([[s[i] for i in range(self.dim)] for s in geometric.getStates()])
        path[0], path[-1] = start, goal
        if first_invalid(path, self.is_valid, cfg.check_step / 2) is not None:
            return None  # a thin obstacle slipped between OMPL's checks: try again
        return path


@dataclass(frozen=True)
class TimingConfig:
    """Speed limits of a time-parametrised joint path, per joint in sim units."""

    fps: float = 30.0
    max_velocity: float = 1.0  # rad/s (m/s for sliding fingers)
    max_acceleration: float = 2.0  # rad/s²


def time_parametrize(path: np.ndarray, timing: TimingConfig) -> np.ndarray:
    """Samples at the control rate along a piecewise-linear path, with a trapezoidal speed profile.

    The path is parametrised by its length in the max-norm (the slowest joint sets the pace), so no
    joint exceeds `max_velocity` and the arm starts and stops smoothly, which position servos track
    far better than a step. The last sample is exactly the goal.
    """
    path = np.asarray(path, float)
    if len(path) < 2:
        return path.copy()
    keep = np.concatenate([[True], np.max(np.abs(np.diff(path, axis=0)), axis=1) > 1e-12])
    path = path[keep]
    seg = np.max(np.abs(np.diff(path, axis=0)), axis=1)
    s_knots = np.concatenate([[0.0], np.cumsum(seg)])
    length = s_knots[-1] if len(path) > 1 else 0.0
    if length < 1e-9:
        return path[-1:].copy()
    v, a = timing.max_velocity, timing.max_acceleration
    t_acc = v / a
    if a * t_acc**2 > length:  # triangular profile: never reaches full speed
        t_acc = np.sqrt(length / a)
        v = a * t_acc
    t_cruise = (length - a * t_acc**2) / v
    total = 2 * t_acc + t_cruise
    t = np.arange(1, int(np.ceil(total * timing.fps)) + 1) / timing.fps
    t = np.minimum(t, total)
    s = np.where(
        t < t_acc,
        0.5 * a * t**2,
        np.where(
            t < t_acc + t_cruise,
            0.5 * a * t_acc**2 + v * (t - t_acc),
            length - 0.5 * a * np.maximum(total - t, 0.0) ** 2,
        ),
    )
    return np.stack([np.interp(s, s_knots, path[:, j]) for j in range(path.shape[1])], axis=1)
