"""The LLM planner: a task sentence and the scene in, a `TaskNode` tree with inferred checks out.

ScalingUp's recursion, per node: the task is rewritten to be specific (its "with ..." state phrase set
aside and put back), its success condition is inferred as code and compiled only through the sandbox,
the model says whether it touches one object or several; several are planned as ordered sub-tasks and
recursed into, one is grounded: the part to take hold of, then, for a free object, what to pick and
where to place it, for an articulated part, whether to open, close or press it. Every choice among
scene names is a multiple-choice call (`LLMBackend.choose`: log-probabilities or a constrained answer),
never a match on free text. Prompts are ours (`prompts/`), in ScalingUp's layout: instructions, then
few-shot examples of our own scenes separated by `#` lines.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lerobot_juicer.envs.state_api import scene_tree
from lerobot_juicer.explore.errors import LLMReplyError
from lerobot_juicer.explore.parsing import (
    parse_one_or_multiple,
    parse_rewrite,
    parse_subtasks,
    split_state_phrase,
)
from lerobot_juicer.explore.sandbox import UnsafeSuccessCode, compile_success_check
from lerobot_juicer.explore.tree import Action, TaskNode

if TYPE_CHECKING:
    from lerobot_juicer.envs.state_api import EnvState
    from lerobot_juicer.explore.llm import LLMBackend, LLMConfig

PROMPTS = Path(__file__).parent / "prompts"
ARTICULATIONS = ("open", "close", "press")
# ScalingUp's per-module token budgets and stops (reference §4.3).
TEXT_TOKENS, SUCCESS_TOKENS = 256, 1024
TEXT_STOP, SUCCESS_STOP = ["#"], ["# robot task", "\ndef "]
COUNTS = ("calls", "requests", "transient_retries", "malformed", "cache_hits", "cache_misses")


@cache
def prompt(name: str) -> str:
    return (PROMPTS / f"{name}.txt").read_text().rstrip("\n")


def _query(base: str, task: str, scene: str, suffix: str) -> str:
    return f"{prompt(base)}\n#\ntask: {task}\nscene:\n{scene}\n{suffix}"


@dataclass
class PlannerConfig:
    max_depth: int = 3  # sub-task levels below the root; deeper nodes are grounded as one action
    max_children: int = 8
    # ScalingUp rewrites every node; with False only the root is rewritten (fewer calls).
    rewrite_every_node: bool = True


@dataclass
class PlanRecord:
    """What the planner asked and decided, kept in the episode's metadata."""

    calls: int = 0
    nodes: list[dict[str, Any]] = field(default_factory=list)


class LLMPlanner:
    """`plan(instruction, state) -> TaskNode` with one LLM backend; its replies go through its cache."""

    def __init__(self, llm: LLMBackend, config: PlannerConfig | None = None):
        self.llm, self.config = llm, config or PlannerConfig()
        self.record = PlanRecord()

    def plan(self, instruction: str, state: EnvState) -> TaskNode:
        self.record = PlanRecord()
        scene = scene_tree(state)
        return self._node(instruction, state, scene, depth=0)

    # ------------------------------------------------------------------ recursion
    def _node(self, query: str, state: EnvState, scene: str, depth: int) -> TaskNode:
        phrase, core = split_state_phrase(query)
        if depth == 0 or self.config.rewrite_every_node:
            core = self._ask(_query("rewrite", core, scene, "reasoning:"), parse_rewrite)
        description = f"{phrase}, {core}" if phrase else core
        check, code = self._success_check(description, state, scene)
        record = {"description": description, "depth": depth, "check_code": code}
        self.record.nodes.append(record)
        if depth < self.config.max_depth:
            count = self._ask(
                _query("one_or_multiple", description, scene, "reasoning:"), parse_one_or_multiple
            )
            record["objects"] = count
            if count == "multiple":
                subtasks = self._ask(_query("subtasks", description, scene, "reasoning:"), parse_subtasks)
                if len(subtasks) > 1 and subtasks != [description]:
                    children = [
                        self._node(s, state, scene, depth + 1) for s in subtasks[: self.config.max_children]
                    ]
                    return TaskNode(description, check, code, children=children)
        action = self._ground(core, state, scene)
        record["action"] = action.to_dict()
        return TaskNode(description, check, code, action=action)

    def _success_check(self, description: str, state: EnvState, scene: str):
        text = (
            f"{prompt('success')}\n\n# robot task: {description}\n{scene_tree(state, line_prefix='# ')}\ndef"
        )
        names = state.names()

        def compile_reply(reply: str):
            try:
                return compile_success_check("def" + reply, names)
            except UnsafeSuccessCode as error:
                raise LLMReplyError(f"the success code was refused: {error}") from None

        check = self._ask(text, compile_reply, tokens=SUCCESS_TOKENS, stop=SUCCESS_STOP)
        return check, check.source

    def _ground(self, core: str, state: EnvState, scene: str) -> Action:
        names = state.names()
        part = self._choose(_query("object_part", core, scene, "answer:"), names)
        joint = state.joint(part)
        if joint is None or joint.kind == "free":
            head = _query("object_part", core, scene, "")
            pick = self._choose(f"{head}pick:", names)
            place = self._choose(f"{head}pick: {pick}.\nplace:", [n for n in names if n != pick])
            return Action("pick_place", {"pick": pick, "place": place})
        kind = self._choose(
            f"{_query('object_part', core, scene, '')}part: {part}.\nmotion:", list(ARTICULATIONS)
        )
        return Action(kind, {"link": part})

    # ------------------------------------------------------------------ calls
    def _ask(self, text: str, parse, tokens: int = TEXT_TOKENS, stop: list[str] | None = None):
        self.record.calls += 1
        return self.llm.ask(text, parse, max_tokens=tokens, stop=stop or TEXT_STOP)

    def _choose(self, text: str, options: list[str]) -> str:
        self.record.calls += 1
        return self.llm.choose(text, options)


@dataclass
class LLMPlanFactory:
    """A picklable `plan_factory(task_name, state)` for `ExploreProducer`: the backend is built per process,
    its replies cached in `cache_dir` (beside the dataset), so a run replays offline bit for bit."""

    llm: LLMConfig
    cache_dir: str
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    offline: bool = False
    _planner: LLMPlanner | None = field(default=None, repr=False)
    _calls: int = field(default=0, repr=False)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_planner": None, "_calls": 0}

    def __call__(self, task_name: str, state: EnvState) -> TaskNode:
        from lerobot_juicer.envs.tasks import get_task_class
        from lerobot_juicer.explore.llm import make_llm

        if self._planner is None:
            self._planner = LLMPlanner(make_llm(self.llm, self.cache_dir, offline=self.offline), self.planner)
        try:
            return self._planner.plan(get_task_class(task_name).instruction, state)
        finally:
            self._calls += self._planner.record.calls

    def counts(self) -> dict[str, int]:
        """This process's totals (`COUNTS`): planner calls, requests that reached the model, retries of
        transient errors, malformed replies, cache hits and misses."""
        if self._planner is None:
            return dict.fromkeys(COUNTS, 0)
        llm = self._planner.llm
        cache = llm.cache
        return {
            "calls": self._calls,
            "requests": llm.stats.requests,
            "transient_retries": llm.stats.transient_retries,
            "malformed": llm.stats.malformed,
            "cache_hits": cache.hits if cache is not None else 0,
            "cache_misses": cache.misses if cache is not None else 0,
        }

    @property
    def record(self) -> PlanRecord | None:
        return None if self._planner is None else self._planner.record
