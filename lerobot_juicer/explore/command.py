"""`juicer-explore`: ScalingUp's data collection — a task sentence planned into a tree of sub-tasks (by an
LLM, or by the task's hand-written plan with `--llm.backend=oracle`), explored with verify & retry,
success-filtered, and written through the shared runner with the sub-task labels in LeRobot's language
columns.

One dataset holds the tasks `--env.task` names (a domain, tasks, or both; one domain, since the domains'
simulator states differ in size): `--dataset.num_episodes` of each, task after task, every episode its
own part merged in order by the runner. Per episode the task tree, its check code, every node's and
step's result and the LLM's counts go into `meta/juicer_explore.jsonl`; the leaves the episode ran
become `language_persistent` rows of style `subtask` (their "with ..." state phrase removed, as
ScalingUp strips it for training); every frame's `task` stays the root instruction. LLM replies are
cached in `<dataset folder>.llm_cache/` beside the dataset, kept across `--resume` and after the run,
so `--offline=true` replays a generation from it.
"""

from __future__ import annotations

import json
import logging
import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig, GenerationReport
from lerobot_juicer.datagen.dataset.generate import generate_for_env
from lerobot_juicer.datagen.dataset.language import write_subtask_labels
from lerobot_juicer.datagen.dataset.writer import WorkDir
from lerobot_juicer.datagen.recording.episode import Episode, PlanningFailed
from lerobot_juicer.envs.configs import JuicerTabletopEnvConfig
from lerobot_juicer.explore.errors import LLMError
from lerobot_juicer.explore.executor import MAX_RETRIES, ExploreProducer
from lerobot_juicer.explore.llm import LLMConfig
from lerobot_juicer.explore.parsing import split_state_phrase
from lerobot_juicer.explore.planner import COUNTS, LLMPlanFactory, PlannerConfig
from lerobot_juicer.explore.sampling import DEFAULT_SAMPLING, check_sampling, explore_config

logger = logging.getLogger(__name__)

GENERATOR = "juicer-explore"
EPISODES_FILE = Path("meta") / "juicer_explore.jsonl"
# Every attempt's counts per task ({task: {"attempts": n, "kept": n, ...}}), kept or not: the success of
# the policy that collected the data.
ATTEMPTS_FILE = Path("meta") / "juicer_explore_attempts.json"
TALLY_FOLDER = "explore_tally"  # in the run's work folder: one counts file per process
ATTEMPT_COUNTS = ("attempts", "planning_failures", "task_solved", "inferred_held", "kept", "retries")


@dataclass(frozen=True)
class Filter:
    description: str
    keep: Callable[[Episode], bool]


# What decides that an explored episode is written; `Episode.success` is the task's own check.
FILTERS: dict[str, Filter] = {
    "manual": Filter("the task's hand-written check (the env's is_success)", lambda e: e.success),
    "inferred": Filter(
        "the root node's inferred check, as the paper filters", lambda e: bool(e.metadata["inferred_success"])
    ),
}


def llm_cache_folder(root: Path) -> Path:
    """`<root>.llm_cache`: beside the dataset and its work folder, so neither an install nor the work
    folder's removal touches it."""
    root = Path(root)
    return root.with_name(root.name + ".llm_cache")


@dataclass
class ExploreCommandConfig(GenerationConfig):
    """`juicer-explore`'s flags: the tabletop env, the LLM (`--llm.*`), the planner and the filter."""

    env: JuicerTabletopEnvConfig = field(default_factory=JuicerTabletopEnvConfig)
    # Who plans: `oracle` (default) is the task's hand-written plan and check, no LLM.
    llm: LLMConfig = field(default_factory=LLMConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    # Verify & retry at every node; false: one pass through the tree (the paper's no-retry baseline).
    retry: bool = True
    # Which episodes are written: manual (the task's hand-written check) or inferred (the root's
    # inferred check, as the paper describes).
    filter: str = "manual"
    # How the skills choose among feasible grasps and placements: diverse (ScalingUp's random draws) or
    # canonical (a demonstrator's habits, for small datasets); see `explore.sampling`.
    sampling: str = DEFAULT_SAMPLING
    # LLM replies only from the cache (a missing one fails that episode); no server is contacted.
    offline: bool = False
    # The LLM reply cache; default `<dataset root>.llm_cache` beside the dataset.
    llm_cache: Path | None = None
    dataset: DatasetConfig = field(default_factory=lambda: DatasetConfig(repo_id="local/juicer_explore"))

    def __post_init__(self):
        super().__post_init__()
        if self.filter not in FILTERS:
            raise ValueError(f"unknown --filter={self.filter!r}; choose one of: {', '.join(FILTERS)}")
        check_sampling(self.sampling)

    @property
    def planner_name(self) -> str:
        return "oracle" if self.llm.backend == "oracle" else "llm"

    def cache_folder(self) -> Path:
        return Path(self.llm_cache) if self.llm_cache else llm_cache_folder(self.dataset.local_root())


@dataclass
class Tally:
    """Counts per task of one process, rewritten to `<folder>/<process>.json` after every attempt, so the
    card can sum every worker's attempts (and a resumed run's), kept or not."""

    folder: str
    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    _name: str | None = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "counts": {}, "_name": None}  # a fresh file in each process

    def add(self, task: str, values: dict[str, int]) -> None:
        mine = self.counts.setdefault(task, {})
        for key, value in values.items():
            mine[key] = mine.get(key, 0) + int(value)
        if self._name is None:
            self._name = f"{os.getpid()}-{uuid.uuid4().hex[:12]}"
        path = Path(self.folder) / f"{self._name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.counts))
        os.replace(tmp, path)

    @staticmethod
    def total(folder: Path) -> dict[str, dict[str, int]]:
        """Every process's counts, summed per task."""
        out: dict[str, dict[str, int]] = {}
        for path in sorted(Path(folder).glob("*.json")):
            for task, values in json.loads(path.read_text()).items():
                mine = out.setdefault(task, {})
                for key, value in values.items():
                    mine[key] = mine.get(key, 0) + value
        return out


@dataclass
class TaskExplorer:
    """The runner's producer: episode `index` explores task `tasks[index // per_task]` (an env of its own
    for tasks other than the runner's), judged by the filter; LLM failures fail the attempt with the
    reason (the runner tries the next seed), an unreachable server stops the run."""

    explore: ExploreProducer
    tasks: list[str]
    per_task: int
    env_kwargs: dict[str, dict]  # task -> JuicerEnv kwargs
    filter: str
    tally: Tally
    _env: Any = field(default=None, repr=False)  # the env of the last task not the runner's

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_env": None}

    def task_of(self, index: int) -> str:
        return self.tasks[min(index // self.per_task, len(self.tasks) - 1)]

    def __call__(self, env, seed: int, index: int = 0) -> Episode:
        task = self.task_of(index)
        before = self._llm_counts()
        try:
            episode = self.explore(self._env_for(task, env), seed, index)
        except LLMError as error:
            self.tally.add(task, {"attempts": 1, "planning_failures": 1, **self._llm_delta(before)})
            raise PlanningFailed(f"the LLM planner failed: {error}") from None
        llm = self._llm_delta(before)
        keep = FILTERS[self.filter].keep(episode)
        metadata = {**episode.metadata, "task": task, "filter": self.filter, "task_success": episode.success}
        factory = self.explore.plan_factory
        if isinstance(factory, LLMPlanFactory):
            metadata["llm"] = llm
            metadata["plan"] = factory.record.nodes if factory.record is not None else []
        if not keep:
            metadata["failure_reason"] = metadata.get("failure_reason") or (
                f"the {self.filter} filter's check does not hold"
            )
        self.tally.add(
            task,
            {
                "attempts": 1,
                "task_solved": episode.success,
                "inferred_held": metadata["inferred_success"],
                "kept": keep,
                "retries": metadata["retries"],
                **llm,
            },
        )
        return replace(episode, success=keep, metadata=metadata)

    def _env_for(self, task: str, env):
        if env.task == task:
            return env
        if self._env is None or self._env.task != task:
            from lerobot_juicer.envs.env import JuicerEnv

            if self._env is not None:
                self._env.close()
            self._env = JuicerEnv(**self.env_kwargs[task])
        return self._env

    def _llm_counts(self) -> dict[str, int]:
        factory = self.explore.plan_factory
        return factory.counts() if isinstance(factory, LLMPlanFactory) else {}

    def _llm_delta(self, before: dict[str, int]) -> dict[str, int]:
        return {k: v - before.get(k, 0) for k, v in self._llm_counts().items()}


# ---------------------------------------------------------------- after the episodes
def leaf_labels(segments: list[dict]) -> list[tuple[int, str]]:
    """(start frame, text) of each leaf node the episode ran, in order: a node segment whose next
    segment is not a node one level down; its state phrase removed; spans of no frames left out."""
    labels = []
    for i, seg in enumerate(segments):
        if seg["step"]:
            continue
        child = segments[i + 1] if i + 1 < len(segments) else None
        if child is not None and child["depth"] == seg["depth"] + 1 and not child["step"]:
            continue
        if seg["end"] > seg["start"]:
            labels.append((seg["start"], split_state_phrase(seg["description"])[1]))
    return labels


@dataclass
class ExploreFinisher:
    """Writes the sub-task labels and `meta/juicer_explore.jsonl` into the merged dataset; returns the
    card's rows (the counts of every attempt, from the tally)."""

    cfg: ExploreCommandConfig
    tasks: list[str]

    def __call__(self, root: Path, metas: list[dict]) -> dict[str, Any]:
        labels = {i: leaf_labels(meta.get("subtasks", [])) for i, meta in enumerate(metas)}
        n_labels = write_subtask_labels(root, labels)
        with (root / EPISODES_FILE).open("w") as out:
            for index, meta in enumerate(metas):
                out.write(json.dumps({"episode_index": index, **meta}, sort_keys=True) + "\n")
        tally = Tally.total(WorkDir(self.cfg.dataset.local_root()).path / TALLY_FOLDER)
        (root / ATTEMPTS_FILE).write_text(json.dumps(tally, indent=1, sort_keys=True) + "\n")
        return self.card_rows(tally, n_labels)

    def card_rows(self, tally: dict[str, dict[str, int]], n_labels: int) -> dict[str, Any]:
        cfg = self.cfg
        total = {k: sum(t.get(k, 0) for t in tally.values()) for k in (*ATTEMPT_COUNTS, *COUNTS)}
        attempts, kept = total["attempts"], total["kept"]
        rows: dict[str, Any] = {
            "planner": (
                "oracle: the tasks' hand-written plans and checks, no LLM"
                if cfg.planner_name == "oracle"
                else "LLM (ScalingUp's recursion with our prompts)"
            ),
            "LLM backend": cfg.llm.backend,
            "LLM model": cfg.llm.model_id or "-",
            "verify & retry": (
                f"on (up to {MAX_RETRIES} attempts per node)" if cfg.retry else "off (one pass: the baseline)"
            ),
            "success filter": f"{cfg.filter}: {FILTERS[cfg.filter].description}",
            "episodes per task": cfg.dataset.num_episodes,
            "successes / attempts (all runs)": f"{kept} / {attempts}",
            "task solved (hand-written check) / attempts": f"{total['task_solved']} / {attempts}",
            "root inferred check held / attempts": f"{total['inferred_held']} / {attempts}",
            "planning failures": total["planning_failures"],
            "node and step retries per success": f"{total['retries'] / max(kept, 1):.2f}",
        }
        if len(self.tasks) > 1:
            for task in self.tasks:
                counts = tally.get(task, {})
                rows[f"{task}: successes / attempts"] = (
                    f"{counts.get('kept', 0)} / {counts.get('attempts', 0)}"
                )
        if cfg.planner_name != "oracle":
            lookups = total["cache_hits"] + total["cache_misses"]
            rows.update(
                {
                    "LLM calls (planner)": total["calls"],
                    "LLM requests sent": total["requests"],
                    "LLM cache hit rate": f"{100 * total['cache_hits'] / max(lookups, 1):.1f} % of {lookups}",
                    "malformed LLM replies (asked again)": total["malformed"],
                    "LLM requests retried (429, 5xx, time-outs)": total["transient_retries"],
                    "LLM reply cache": (
                        f"`{cfg.llm_cache}`"
                        if cfg.llm_cache
                        else f"`{cfg.cache_folder().name}/` beside this dataset"
                    )
                    + ", not part of it; the same command with --offline=true replays the generation from it",
                }
            )
        rows["sub-task labels"] = (
            f"{n_labels} `language_persistent` rows of style `subtask`: the leaves each episode ran, "
            f"state phrases removed; trees, checks and per-node results in `{EPISODES_FILE.as_posix()}`"
        )
        return rows


# ---------------------------------------------------------------- the command
def check_tasks(cfg: ExploreCommandConfig) -> list[str]:
    """The tasks to explore, after the checks that need no episode: one domain, plans for the oracle,
    a reachable server for an online LLM."""
    from lerobot_juicer.envs.tasks import get_task_class
    from lerobot_juicer.explore.oracle import plan_for

    tasks = cfg.env.task_names()
    domains = list(dict.fromkeys(get_task_class(t).domain for t in tasks))
    if len(domains) > 1:
        raise ValueError(
            f"--env.task={cfg.env.task} spans the domains {', '.join(domains)}, whose simulator states "
            "differ in size; explore one domain per dataset"
        )
    if cfg.planner_name == "oracle":
        for task in tasks:
            plan_for(task)  # no plan: the tasks with plans are listed
    elif not cfg.offline and cfg.llm.backend == "openai":
        from lerobot_juicer.explore.llm.openai_backend import DEFAULT_API_BASE, check_reachable

        check_reachable(cfg.llm.api_base or DEFAULT_API_BASE, cfg.llm.timeout_s)
    return tasks


def make_producer(cfg: ExploreCommandConfig, tasks: list[str]) -> TaskExplorer:
    skills = explore_config(cfg.sampling)
    if cfg.planner_name == "oracle":
        explore = ExploreProducer(retry=cfg.retry, config=skills)
    else:
        factory = LLMPlanFactory(cfg.llm, str(cfg.cache_folder()), cfg.planner, cfg.offline)
        explore = ExploreProducer(plan_factory=factory, retry=cfg.retry, config=skills, planner="llm")
    kwargs = {t: cfg.env.generation_kwargs(t) for t in tasks}
    tally = Tally(str(WorkDir(cfg.dataset.local_root()).path / TALLY_FOLDER))
    return TaskExplorer(explore, tasks, cfg.dataset.num_episodes, kwargs, cfg.filter, tally)


def run(cfg: ExploreCommandConfig) -> GenerationReport:
    """Explore `--dataset.num_episodes` episodes of each task into one dataset at `--dataset.root`."""
    tasks = check_tasks(cfg)
    producer = make_producer(cfg, tasks)
    # What the runner records (card, fingerprint): every task's episodes, and no API key.
    recorded = replace(
        cfg,
        dataset=replace(cfg.dataset, num_episodes=cfg.dataset.num_episodes * len(tasks)),
        llm=replace(cfg.llm, api_key="<redacted>" if cfg.llm.api_key else None),
    )
    details = {"planner": cfg.planner_name, "tasks": tasks}
    if cfg.planner_name != "oracle":
        details["llm_cache"] = str(cfg.cache_folder())
    return generate_for_env(
        recorded,
        replace(cfg.env, task=tasks[0]),
        producer,
        generator=GENERATOR,
        card_details=details,
        finish=ExploreFinisher(cfg, tasks),
    )
