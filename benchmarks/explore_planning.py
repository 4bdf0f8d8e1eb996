"""ScalingUp's Table 4 at our scale: planning and success-code accuracy of an LLM backend against the
hand-written plans and checks of the 18 tabletop tasks (`explore/oracle.py`).

    .venv/bin/python benchmarks/explore_planning.py --llm.backend=oracle
    .venv/bin/python benchmarks/explore_planning.py --llm.backend=transformers --llm.model_id=<model.gguf> \
        --llm.max_retries=0

`--llm.max_retries=0` scores each step's first answer (greedy at temperature 0); with juicer-explore's
default a step whose reply is out of format is asked again at `--llm.retry_temperature`. Only the
planning side runs: per task, the env is built and reset (seed 0) for the prompts' scene, and
the truth states are made by placing objects and joints (`testing/tabletop_states.py`); nothing is
executed. Per task:

- **success code**: the root's description (the instruction as the planner rewrites it; the instruction
  itself when the rewrite fails) is asked for its success code once, through the same prompt and cache
  as the planner's first attempt. The code is compiled through the sandbox (or refused by it) and
  evaluated on every truth state, each paired with the reset state as `init_state`. It is *correct* when
  it agrees with the hand-written check on all of them; a run-time error counts as disagreement.
- **planning**: the planner's tree (`explore/planner.py`, juicer-explore's recursion) is reduced to its
  leaves in execution order, each a primitive and its grounded names (`pick_place(amazon package,
  mailbox)`, `open(mailbox lid handle)`). The plan is *correct* when that sequence equals the oracle's;
  `leaf score` = longest common subsequence / the longer sequence's length (1 iff correct), and `names`
  = the share of the oracle's grounded names the plan uses anywhere. A planner that fails (replies out of
  format, code the sandbox refuses at every attempt) has no leaves and scores 0.

The reference gives Table 4's numbers (GPT-3 82.0 / 91.1, 10 samples per task) but not how a plan was
judged; the exact leaf-sequence match is ours. `--samples N` (with `--llm.temperature` > 0) asks N
seeds per task (`--llm.seed` + i). Results: `<out>/<backend>[_<model>].json` and `.md`.
"""

from __future__ import annotations

import json
import logging
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import draccus

from lerobot_juicer.explore.errors import LLMError
from lerobot_juicer.explore.llm import LLMConfig
from lerobot_juicer.explore.planner import PlannerConfig
from lerobot_juicer.explore.sandbox import SuccessCheckError, UnsafeSuccessCode, compile_success_check
from lerobot_juicer.explore.tree import TaskNode

RESULTS = Path(__file__).parent / "results" / "explore_planning"


@dataclass
class PlanningBenchConfig:
    llm: LLMConfig = field(default_factory=LLMConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    tasks: list[str] | None = None  # default: every task with a hand-written plan
    robot: str = "panda"
    samples: int = 1
    out: Path = RESULTS
    llm_cache: Path = Path("outputs/explore_planning/llm_cache")
    offline: bool = False  # replies only from the cache


# ---------------------------------------------------------------- what a planner said
@dataclass
class PlanSample:
    """One sample of one task: the root's success code (or None) and the tree's leaves (or the failure)."""

    task: str
    description: str
    code: str | None
    leaves: list[list[str]] | None  # [kind, *names] per leaf, in execution order
    failure: str | None = None  # why the planner gave no tree
    code_failure: str | None = None  # why no success code came back
    tree: dict[str, Any] | None = None


def leaves_of(tree: TaskNode) -> list[list[str]]:
    """Each leaf's [primitive, *grounded names], in the order the leaves run."""
    return [[n.action.kind, *n.action.names()] for n in tree.walk() if n.action is not None]


def oracle_sample(task: str, state) -> PlanSample:
    from lerobot_juicer.explore.oracle import plan_for

    tree = plan_for(task, state)
    return PlanSample(task, tree.description, tree.check_code, leaves_of(tree), tree=tree.to_dict())


def llm_sample(planner, task: str, state) -> PlanSample:
    """Asks what juicer-explore's planner asks, in its order, through its cache; failures are recorded."""
    from lerobot_juicer.envs.state_api import scene_tree
    from lerobot_juicer.envs.tasks import get_task_class
    from lerobot_juicer.explore.planner import SUCCESS_STOP, SUCCESS_TOKENS, success_prompt

    instruction = get_task_class(task).instruction
    try:
        description = planner.describe(instruction, scene_tree(state))[0]
    except LLMError:
        description = instruction
    code, code_failure = None, None
    try:
        code = "def" + planner.llm.complete(
            success_prompt(description, state), max_tokens=SUCCESS_TOKENS, stop=SUCCESS_STOP
        )
    except LLMError as error:
        code_failure = str(error)
    try:
        tree = planner.plan(instruction, state)
    except LLMError as error:
        return PlanSample(task, description, code, None, str(error), code_failure)
    return PlanSample(task, description, code, leaves_of(tree), None, code_failure, tree.to_dict())


def collect(cfg: PlanningBenchConfig, tasks: list[str], envs: dict[str, Any]) -> list[PlanSample]:
    """Every task's samples (the oracle: its hand-written plan, once)."""
    from dataclasses import replace

    from lerobot_juicer.explore.llm import make_llm
    from lerobot_juicer.explore.planner import LLMPlanner

    if cfg.llm.backend == "oracle":
        return [oracle_sample(t, envs[t].state()) for t in tasks]
    out = []
    for i in range(cfg.samples):
        llm = make_llm(replace(cfg.llm, seed=cfg.llm.seed + i), cfg.llm_cache, offline=cfg.offline)
        planner = LLMPlanner(llm, cfg.planner)
        for task in tasks:
            begin = time.perf_counter()
            out.append(llm_sample(planner, task, envs[task].state()))
            logging.info("%s sample %d: %.0f s", task, i, time.perf_counter() - begin)
    return out


# ---------------------------------------------------------------- the truth
@dataclass(frozen=True)
class Truth:
    """A state whose answer the hand-written check gives: (`init`, `final`) and that answer."""

    label: str
    init: Any
    final: Any
    solved: bool


def truths_of(task: str, env) -> list[Truth]:
    """The reset state and the domain's edited states (`testing/tabletop_states.py`), answered by the
    oracle's root check, which must agree with the task's own conditions; at least one of each answer.

    Raises:
        ValueError: the states do not include both a solved and an unsolved one, or the two checks differ.
    """
    from lerobot_juicer.explore.oracle import plan_for
    from lerobot_juicer.testing.tabletop_states import truth_states

    states = truth_states(env)
    init = states[0][1]
    check = plan_for(task, init).check
    out = []
    for label, state in states:
        solved = bool(check(init, state))
        if solved != all(env.task_impl.conditions(state)):
            raise ValueError(f"{task}: the oracle's check and the task's conditions differ on {label!r}")
        out.append(Truth(label, init, state, solved))
    if len({t.solved for t in out}) < 2:
        raise ValueError(
            f"{task}: the truth states need a solved and an unsolved one, got {[t.label for t in out]}"
        )
    return out


# ---------------------------------------------------------------- scoring
@dataclass
class CodeScore:
    """`status`: correct (agrees on every truth state), wrong, refused (by the sandbox) or missing."""

    status: str
    reason: str | None = None
    agrees: dict[str, bool] = field(default_factory=dict)  # truth label -> agreement

    @property
    def compiled(self) -> bool:
        return self.status in ("correct", "wrong")


def score_code(code: str | None, names: list[str], truths: list[Truth]) -> CodeScore:
    """The success code compiled through the sandbox and compared with the truth on every state."""
    if code is None:
        return CodeScore("missing", "no success code came back")
    try:
        check = compile_success_check(code, names)
    except UnsafeSuccessCode as error:
        return CodeScore("refused", str(error))
    agrees, reason = {}, None
    for truth in truths:
        try:
            agrees[truth.label] = check(truth.init, truth.final) == truth.solved
        except SuccessCheckError as error:
            agrees[truth.label] = False
            reason = reason or f"{truth.label}: {error}"
        if not agrees[truth.label] and reason is None:
            reason = f"says {not truth.solved} on {truth.label!r}"
    return CodeScore("correct" if all(agrees.values()) else "wrong", reason, agrees)


@dataclass
class PlanScore:
    exact: bool  # the leaf sequence equals the oracle's
    leaf_score: float  # longest common subsequence of leaves / the longer sequence's length
    names: float  # share of the oracle's grounded names the plan uses anywhere


def _lcs(a: list, b: list) -> int:
    table = [[0] * (len(b) + 1) for _ in range(len(a) + 1)]
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            table[i + 1][j + 1] = table[i][j] + 1 if x == y else max(table[i][j + 1], table[i + 1][j])
    return table[-1][-1]


def score_plan(leaves: list[list[str]] | None, truth: list[list[str]]) -> PlanScore:
    """A plan's leaves against the oracle's (both [kind, *names] in execution order); None: no plan."""
    if not truth:
        raise ValueError("the oracle plan has no leaves")
    if not leaves:
        return PlanScore(False, 0.0, 0.0)
    pred, want = [tuple(leaf) for leaf in leaves], [tuple(leaf) for leaf in truth]
    used = {name for leaf in pred for name in leaf[1:]}
    wanted = {name for leaf in want for name in leaf[1:]}
    return PlanScore(
        pred == want, _lcs(pred, want) / max(len(pred), len(want)), len(used & wanted) / len(wanted)
    )


# ---------------------------------------------------------------- the run
def model_name(llm: LLMConfig) -> str:
    """The model's last path component (no folders of this machine in the results)."""
    return Path(llm.model_id).name if llm.model_id else "-"


def result_stem(llm: LLMConfig) -> str:
    if llm.backend == "oracle":
        return "oracle"
    return re.sub(r"[^0-9A-Za-z._-]+", "_", f"{llm.backend}_{model_name(llm)}")


def score_all(
    samples: list[PlanSample], truths: dict[str, list[Truth]], oracle: dict[str, list]
) -> list[dict]:
    rows = []
    for s in samples:
        names = truths[s.task][0].init.names()
        code, plan = score_code(s.code, names, truths[s.task]), score_plan(s.leaves, oracle[s.task])
        rows.append(
            {"sample": asdict(s), "code": {**asdict(code), "compiled": code.compiled}, "plan": asdict(plan)}
        )
    return rows


def summarize(rows: list[dict]) -> dict[str, float]:
    n = len(rows)

    def pct(values) -> float:
        return round(100.0 * sum(values) / n, 1)

    return {
        "samples": n,
        "planning_accuracy": pct(r["plan"]["exact"] for r in rows),
        "mean_leaf_score": pct(r["plan"]["leaf_score"] for r in rows),
        "grounded_names": pct(r["plan"]["names"] for r in rows),
        "plans_returned": pct(r["sample"]["leaves"] is not None for r in rows),
        "success_code_accuracy": pct(r["code"]["status"] == "correct" for r in rows),
        "code_compiled": pct(r["code"]["compiled"] for r in rows),
        "code_refused": pct(r["code"]["status"] == "refused" for r in rows),
        "code_missing": pct(r["code"]["status"] == "missing" for r in rows),
    }


def leaf_text(leaves: list[list[str]] | None) -> str:
    return "-" if not leaves else "; ".join(f"{leaf[0]}({', '.join(leaf[1:])})" for leaf in leaves)


def markdown(cfg: PlanningBenchConfig, rows: list[dict], summary: dict, seconds: float) -> str:
    head = f"`--llm.backend={cfg.llm.backend}`" + (
        f" `{model_name(cfg.llm)}` (api={cfg.llm.api}, temperature {cfg.llm.temperature}, "
        f"max_retries {cfg.llm.max_retries})"
        if cfg.llm.backend != "oracle"
        else ""
    )
    lines = [
        f"Planning and success-code accuracy, {head}, robot {cfg.robot}, {summary['samples']} samples, "
        f"{seconds:.0f} s.",
        "",
        "| task | success code | states agreed | plan | leaf score | names | leaves (or failure) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s, code, plan = r["sample"], r["code"], r["plan"]
        agreed = f"{sum(code['agrees'].values())}/{len(code['agrees'])}" if code["agrees"] else "-"
        what = leaf_text(s["leaves"]) if s["leaves"] else (s["failure"] or "-")
        lines.append(
            f"| {s['task']} | {code['status']} | {agreed} | {'exact' if plan['exact'] else 'wrong'} | "
            f"{plan['leaf_score']:.2f} | {plan['names']:.2f} | {what[:160].replace('|', '/')} |"
        )
    lines += [
        "",
        f"Planning accuracy {summary['planning_accuracy']} % (mean leaf score {summary['mean_leaf_score']} %, "
        f"grounded names {summary['grounded_names']} %, plans returned {summary['plans_returned']} %); "
        f"success-code accuracy {summary['success_code_accuracy']} % (compiled {summary['code_compiled']} %, "
        f"refused by the sandbox {summary['code_refused']} %, missing {summary['code_missing']} %).",
    ]
    return "\n".join(lines) + "\n"


def run(cfg: PlanningBenchConfig) -> dict:
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.explore.oracle import plan_for, tasks_with_plans

    if cfg.samples < 1:
        raise ValueError(f"--samples must be >= 1, got {cfg.samples}")
    if cfg.samples > 1 and cfg.llm.temperature == 0:
        raise ValueError("--samples > 1 needs --llm.temperature > 0 (greedy samples are all the same)")
    begin = time.perf_counter()
    tasks = cfg.tasks or tasks_with_plans()
    envs = {}
    for task in tasks:
        envs[task] = JuicerEnv(task=task, robot=cfg.robot, obs_type="state")
        envs[task].reset(seed=0)
    truths = {t: truths_of(t, envs[t]) for t in tasks}
    oracle = {t: leaves_of(plan_for(t, envs[t].state())) for t in tasks}
    samples = collect(cfg, tasks, envs)
    rows = score_all(samples, truths, oracle)
    summary = summarize(rows)
    seconds = time.perf_counter() - begin
    llm = {
        k: v for k, v in asdict(cfg.llm).items() if k not in ("api_key", "api_base", "model_id", "gguf_file")
    }
    result = {
        "backend": cfg.llm.backend,
        "model": model_name(cfg.llm),
        "llm": llm,
        "planner": asdict(cfg.planner),
        "robot": cfg.robot,
        "truth_states": {t: [(x.label, x.solved) for x in truths[t]] for t in tasks},
        "summary": summary,
        "seconds": round(seconds, 1),
        "rows": rows,
    }
    cfg.out.mkdir(parents=True, exist_ok=True)
    stem = result_stem(cfg.llm)
    (cfg.out / f"{stem}.json").write_text(json.dumps(result, indent=1) + "\n")
    text = markdown(cfg, rows, summary, seconds)
    (cfg.out / f"{stem}.md").write_text(text)
    print(text)
    for env in envs.values():
        env.close()
    return result


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    run(draccus.parse(PlanningBenchConfig))


if __name__ == "__main__":
    main()
