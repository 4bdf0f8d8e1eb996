"""Running a task tree with verify & retry, and the episode producer of exploration.

Every node runs its children in order (a leaf: its action's steps), then its check is asked about
(the state when the node began, the state now). On failure the robot recovers (`skills.recover`) and
the node runs again with fresh samples, up to `max_retries` attempts; grasp steps are retried the same
way under their own check. The simulation is never reset: the sim clock only runs forward, and the
episode stops when the env terminates (the task solved, or a failure such as a dropped object) or the
task's time budget (`episode_seconds`) is spent. Attempts that move nothing (no grasp or path found,
nothing to recover) count as idle; `max_idle_attempts` of them in a row end the episode, since the
scene they would plan in is the same each time.

Each node and step leaves a `Segment` (description, [start, end) frame indices, attempts, success)
in pre-order: the sub-trajectory labels of the episode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

from lerobot_juicer.datagen.recording.episode import Episode, PlanningFailed, Source
from lerobot_juicer.explore.context import ExploreConfig, ExploreRngs, SkillContext, Tools
from lerobot_juicer.explore.control import Controller, EpisodeOver
from lerobot_juicer.explore.skills import SkillFailed, recover, steps_for

if TYPE_CHECKING:
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.state_api import EnvState
    from lerobot_juicer.explore.tree import TaskNode

MAX_RETRIES = 100  # ScalingUp's attempts per node
MAX_REASONS = 5  # failure reasons kept per segment: the latest


@dataclass(frozen=True)
class ExecutorConfig:
    retry: bool = True  # False: one pass through the tree (the paper's no-retry baseline)
    max_retries: int = MAX_RETRIES
    max_idle_attempts: int = 3
    settle_seconds: float = 0.5  # held after a leaf's action, before its check

    def __post_init__(self):
        if self.max_retries < 1 or self.max_idle_attempts < 1:
            raise ValueError("ExecutorConfig: max_retries and max_idle_attempts must be at least 1")


@dataclass
class Segment:
    """A node's or step's span of frames [start, end) and how it went."""

    description: str
    depth: int
    start: int
    end: int = -1
    attempts: int = 0
    success: bool = False
    step: bool = False  # a skill's step (a grasp, a placement) rather than a node of the tree
    reasons: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class Executor:
    """Runs one tree in one episode; `segments` and `stop_reason` say what happened."""

    def __init__(self, ctx: SkillContext, config: ExecutorConfig = ExecutorConfig()):
        self.ctx, self.config = ctx, config
        self.segments: list[Segment] = []
        self.stop_reason: str | None = None
        self._idle = 0

    def run(self, root: TaskNode) -> bool:
        """Execute `root`; True when its check held at its end.

        Raises:
            ValueError: the tree names something the scene does not have.
        """
        index = self.ctx.state().index
        for name in root.names():
            index.resolve(name)
        try:
            return self._node(root, 0)
        except EpisodeOver as over:
            self.stop_reason = over.reason
            return self.segments[0].success

    def _node(self, node: TaskNode, depth: int) -> bool:
        if node.action is not None:
            steps = steps_for(node.action)

            def body():
                for step in steps:
                    self._attempts(
                        step.description, depth + 1, lambda s=step: s.run(self.ctx), step.check, True
                    )
                self.ctx.hold(self.config.settle_seconds)

        else:

            def body():
                for child in node.children:
                    self._node(child, depth + 1)

        return self._attempts(node.description, depth, body, node.check, False)

    def _attempts(
        self,
        description: str,
        depth: int,
        body: Callable[[], None],
        check: Callable[[EnvState, EnvState], bool] | None,
        step: bool,
    ) -> bool:
        """Run `body` until `check` holds (once when there is no check, or without retry)."""
        ctl = self.ctx.ctl
        seg = Segment(description, depth, ctl.frame_index, step=step)
        self.segments.append(seg)
        init = self.ctx.state()
        limit = self.config.max_retries if (self.config.retry and check is not None) else 1
        try:
            for attempt in range(1, limit + 1):
                seg.attempts = attempt
                before = ctl.frame_index
                completed = self._try(body, seg)
                seg.success = check(init, self.ctx.state()) if check is not None else completed
                if completed and not seg.success:
                    _note(seg, "its check does not hold")
                if seg.success or attempt == limit:
                    break
                recover(self.ctx)
                self._count_idle(before, seg)
        except EpisodeOver:
            # Cut short: judged on where it got to; a step without a check by whether the task got solved.
            state = self.ctx.state()
            seg.success = check(init, state) if check is not None else bool(ctl.info["is_success"])
            raise
        finally:
            seg.end = ctl.frame_index
        return seg.success

    @staticmethod
    def _try(body: Callable[[], None], seg: Segment) -> bool:
        try:
            body()
            return True
        except (SkillFailed, PlanningFailed) as err:
            _note(seg, str(err))
            return False

    def _count_idle(self, before: int, seg: Segment) -> None:
        self._idle = self._idle + 1 if self.ctx.ctl.frame_index == before else 0
        if self._idle >= self.config.max_idle_attempts:
            last = seg.reasons[-1] if seg.reasons else "the check does not hold"
            raise EpisodeOver(f"{self._idle} attempts in a row moved nothing ({last})")


def _note(seg: Segment, reason: str) -> None:
    seg.reasons.append(reason)
    del seg.reasons[:-MAX_REASONS]


def explore_episode(
    env: JuicerEnv,
    root: TaskNode,
    seed: int,
    observation: dict[str, Any],
    tools: Tools,
    config: ExploreConfig | None = None,
    executor: ExecutorConfig | None = None,
    planner: str = "oracle",
) -> Episode:
    """Run `root` in `env` (just reset with `seed`, `observation` its first) and return the episode.

    `success` is the task's own check (the env's `is_success`), as ScalingUp's root; the root node's
    check is `inferred_success` in the metadata, beside the tree, the segments and the retries.
    """
    config, executor = config or ExploreConfig(), executor or ExecutorConfig()
    ctl = Controller(env, observation, deadline=float(env.task_impl.episode_seconds))
    ctx = SkillContext(env, ctl, tools, ExploreRngs.for_seed(seed), config)
    runner = Executor(ctx, executor)
    inferred = runner.run(root)
    info = ctl.info
    segments = [s.to_dict() for s in runner.segments]
    metadata: dict[str, Any] = {
        "planner": planner,
        "retry": executor.retry,
        "tree": root.to_dict(),
        "subtasks": segments,
        "inferred_success": bool(inferred),
        "retries": sum(s["attempts"] - 1 for s in segments),
        "sim_seconds": ctl.time,
    }
    if runner.stop_reason is not None:
        metadata["stop_reason"] = runner.stop_reason
    if not info["is_success"]:
        metadata["failure_reason"] = (
            info.get("failure_reason") or runner.stop_reason or "the task is not solved"
        )
    return Episode(
        frames=ctl.frames,
        success=bool(info["is_success"]),
        source=Source.EXPLORED,
        seed=seed,
        metadata=metadata,
    )


def _oracle_plan(task: str, scene: EnvState) -> TaskNode:
    from lerobot_juicer.explore.oracle import plan_for

    return plan_for(task, scene)


@dataclass
class ExploreProducer:
    """Explores each episode with the tree `plan_factory(task_name, scene)` builds (default: the oracle's
    hand-written plan); picklable for the runner's workers, the planning tools rebuilt per process."""

    plan_factory: Callable[[str, Any], TaskNode] = _oracle_plan
    retry: bool = True  # False: the no-retry baseline (overrides `executor.retry`)
    config: ExploreConfig = field(default_factory=ExploreConfig)
    executor: ExecutorConfig | None = None
    planner: str = "oracle"
    _tools: tuple[Any, Tools] | None = field(default=None, repr=False)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_tools": None}

    def __call__(self, env: JuicerEnv, seed: int, index: int = 0) -> Episode:
        observation, _ = env.reset(seed=seed)
        key = (id(env.model), env.robot.name)
        if self._tools is None or self._tools[0] != key:
            self._tools = (key, Tools.for_env(env, self.config))
        root = self.plan_factory(env.task, env.state())
        executor = replace(self.executor or ExecutorConfig(), retry=self.retry)
        return explore_episode(
            env, root, seed, observation, self._tools[1], self.config, executor, self.planner
        )
