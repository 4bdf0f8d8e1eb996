"""`juicer-explore` through its real command line: datasets LeRobot loads, with the sub-task labels in its
language columns; an LLM run answered by a scripted server replayed offline from the reply cache; bad
input ended with one line."""

import dataclasses
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.envs.tasks import get_task_class
from lerobot_juicer.explore.checks import Not
from lerobot_juicer.explore.command import ExploreCommandConfig, Tally, TaskExplorer, leaf_labels
from lerobot_juicer.explore.executor import ExploreProducer
from lerobot_juicer.explore.llm import LLMConfig
from lerobot_juicer.explore.oracle import plan_for
from lerobot_juicer.explore.parsing import split_state_phrase
from lerobot_juicer.explore.planner import LLMPlanFactory

REPO = Path(__file__).resolve().parents[2]
INSTRUCTION = get_task_class("balance").instruction
TO_TABLE = "move the school bus toy onto the table"
TO_BLOCK = "with the school bus toy on the table, move the school bus toy onto the red block"


def _explore(*args: str, timeout: float = 500) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    command = [sys.executable, "-m", "lerobot_juicer.scripts.juicer_explore", *args]
    return subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def _balance_args(root: Path, episodes: int = 2) -> list[str]:
    return [
        "--env.task=balance",
        "--env.robot=panda",
        "--env.obs_type=state",
        f"--dataset.num_episodes={episodes}",
        "--dataset.repo_id=local/explored",
        f"--dataset.root={root}",
        "--max_attempts=1",
    ]


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("local/explored", root=root)


def _episodes(root: Path) -> list[dict]:
    return [json.loads(line) for line in (root / "meta" / "juicer_explore.jsonl").read_text().splitlines()]


def _labels(ds) -> list[list[tuple[float, str]]]:
    """Per episode, its subtask rows as (timestamp, text), read from its first frame (every frame of an
    episode carries the same persistent rows)."""
    starts = ds.meta.episodes["dataset_from_index"]
    out = []
    for start in starts:
        rows = ds[int(start)]["language_persistent"]
        assert all(r["style"] == "subtask" for r in rows)
        out.append([(r["timestamp"], r["content"]) for r in rows])
    return out


def _card_rows(root: Path) -> dict[str, str]:
    rows = {}
    for line in (root / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and len(cells) == 2:
            rows[cells[0]] = cells[1]
    return rows


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _last_line(run: subprocess.CompletedProcess) -> str:
    return run.stderr.strip().splitlines()[-1]


# ---------------------------------------------------------------- bad input
def test_an_unknown_filter_lists_the_filters():
    with pytest.raises(ValueError, match="unknown --filter='llm'; choose one of: manual, inferred"):
        ExploreCommandConfig(filter="llm")


def test_an_unknown_sampling_lists_the_styles_with_what_each_does():
    with pytest.raises(ValueError, match=r"unknown --sampling='tidy'; choose one of: diverse \(ScalingUp's"):
        ExploreCommandConfig(sampling="tidy")


def test_an_unreachable_server_ends_with_one_line_naming_the_flag(tmp_path):
    api_base = f"http://127.0.0.1:{_free_port()}/v1"
    run = _explore(
        *_balance_args(tmp_path / "ds"),
        "--llm.backend=openai",
        f"--llm.api_base={api_base}",
        "--llm.model_id=m",
    )
    assert run.returncode != 0
    assert f"no LLM server answers at --llm.api_base={api_base}" in _last_line(run)
    assert "--offline=true" in _last_line(run)
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "ds").exists() and not (tmp_path / "ds.work").exists()


def test_leaf_labels_are_the_leaves_that_ran_in_order_without_state_phrases():
    segments = [
        {"description": "root", "depth": 0, "start": 0, "end": 30, "step": False},
        {"description": "open it", "depth": 1, "start": 0, "end": 10, "step": False},
        {"description": "grasp the handle", "depth": 2, "start": 0, "end": 5, "step": True},
        {"description": "with it opened, put the box in", "depth": 1, "start": 10, "end": 20, "step": False},
        {"description": "grasp the box", "depth": 2, "start": 10, "end": 15, "step": True},
        {"description": "open it", "depth": 1, "start": 20, "end": 30, "step": False},  # the root retried
        {"description": "with it opened, put the box in", "depth": 1, "start": 30, "end": 30, "step": False},
    ]
    assert leaf_labels(segments) == [(0, "open it"), (10, "put the box in"), (20, "open it")]
    alone = [{"description": "root", "depth": 0, "start": 0, "end": 9, "step": False}]
    assert leaf_labels(alone) == [(0, "root")]


# ---------------------------------------------------------------- the producer
def _doubting_plan(task, scene):
    """The oracle's plan, whose root check says the opposite of the task's own."""
    root = plan_for(task, scene)
    return dataclasses.replace(root, check=Not(root.check))


def test_the_filter_decides_what_is_kept_and_every_attempt_is_tallied(tmp_path, balance_envs):
    env = balance_envs["panda"]
    tally = Tally(str(tmp_path / "tally"))
    explore = ExploreProducer(plan_factory=_doubting_plan, retry=False)
    inferred = TaskExplorer(explore, ["balance"], 1, {}, "inferred", tally)
    episode = inferred(env, seed=0)
    assert episode.metadata["task_success"] and not episode.metadata["inferred_success"]
    assert (
        not episode.success
        and episode.metadata["failure_reason"] == "the inferred filter's check does not hold"
    )
    manual = dataclasses.replace(inferred, filter="manual")(env, seed=0)
    assert manual.success and "failure_reason" not in manual.metadata
    counts = Tally.total(tmp_path / "tally")["balance"]
    assert {k: counts[k] for k in ("attempts", "task_solved", "inferred_held", "kept")} == {
        "attempts": 2,
        "task_solved": 2,
        "inferred_held": 0,
        "kept": 1,
    }


def test_a_model_that_never_answers_in_format_fails_the_attempt_with_the_reason(
    tmp_path, server, balance_envs
):
    llm = LLMConfig(backend="openai", api_base=server.api_base, model_id="scripted", max_retries=1)
    factory = LLMPlanFactory(llm, str(tmp_path / "cache"))
    explorer = TaskExplorer(
        ExploreProducer(plan_factory=factory, planner="llm"),
        ["balance"],
        1,
        {},
        "manual",
        Tally(str(tmp_path / "t")),
    )
    server.queue("I would rather not.", "Still no.")
    with pytest.raises(PlanningFailed, match="the LLM planner failed: 2 replies were not in format"):
        explorer(balance_envs["panda"], seed=0)
    counts = Tally.total(tmp_path / "t")["balance"]
    assert counts["planning_failures"] == 1 and counts["malformed"] == 2 and counts["requests"] == 2


# ---------------------------------------------------------------- oracle
@pytest.mark.slow
def test_the_oracle_writes_a_dataset_lerobot_loads_with_subtask_labels(tmp_path):
    root = tmp_path / "ds"
    run = _explore(*_balance_args(root))
    assert run.returncode == 0, run.stderr[-3000:]
    ds = _load(root)
    assert ds.meta.total_episodes == 2
    assert {ds[i]["task"] for i in range(0, len(ds), 97)} == {INSTRUCTION}
    leaves = [split_state_phrase(n.description)[1] for n in plan_for("balance").walk() if n.action]
    assert _labels(ds) == [[(0.0, text) for text in leaves]] * 2
    episodes = _episodes(root)
    assert [e["episode_index"] for e in episodes] == [0, 1]
    for episode in episodes:
        assert episode["tree"] == plan_for("balance").to_dict()
        assert episode["task_success"] and episode["inferred_success"] and episode["planner"] == "oracle"
        assert episode["subtasks"][0]["end"] == episode["frames"]
    card = _card_rows(root)
    assert card["planner"].startswith("oracle") and card["success filter"].startswith("manual")
    assert card["successes / attempts (all runs)"] == "2 / 2"
    assert "LLM cache hit rate" not in card
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["features"]["language_persistent"]["dtype"] == "language"


# ---------------------------------------------------------------- an LLM, then its cache
def _replies() -> list[str]:
    """What the planner asks for balance with --planner.max_depth=1, in order, answered as a model that
    splits the task in two would: the root (rewrite, check, one or multiple, sub-tasks), then each
    sub-task (rewrite, check, the part, what to pick, where to place it)."""
    on = '(init_state, final_state):\n    return check_on_top_of(final_state, "school bus toy", "{}")'
    leaf = [
        ("move the school bus toy onto the table", "table"),
        ("move the school bus toy onto the red block", "red block"),
    ]
    replies = [
        f"reasoning: the bus and the block are named.\nanswer: {INSTRUCTION}",
        " bus_on_block" + on.format("red block"),
        "reasoning: the bus is set down first.\nanswer: multiple",
        f"reasoning: down, then up.\nanswer:\n1. {TO_TABLE}\n2. {TO_BLOCK}",
    ]
    for rewrite, place in leaf:
        replies += [
            f"reasoning: specific.\nanswer: {rewrite}",
            " on_it" + on.format(place),
            "school bus toy",
            "school bus toy",
            place,
        ]
    return replies


def _actions(ds) -> np.ndarray:
    return np.stack([np.asarray(a) for a in ds.hf_dataset["action"]])


@pytest.mark.slow
def test_an_llm_run_replays_offline_from_its_cache(tmp_path, server):
    root = tmp_path / "ds"
    replies = _replies()
    server.queue(*replies)
    llm = ["--llm.backend=openai", f"--llm.api_base={server.api_base}", "--llm.model_id=scripted"]
    args = [*_balance_args(root), *llm, "--planner.max_depth=1"]
    run = _explore(*args)
    assert run.returncode == 0, run.stderr[-3000:]
    # Both episodes plan the same prompts: the second is answered from the cache.
    assert not server.replies and len(server.requests) == len(replies)
    ds = _load(root)
    labels = _labels(ds)
    episodes = _episodes(root)
    for episode, rows in zip(episodes, labels, strict=True):
        assert [text for _, text in rows] == [TO_TABLE, TO_TABLE.replace("table", "red block")]
        assert rows[0][0] == 0.0 < rows[1][0]
        second = next(s for s in episode["subtasks"] if s["description"] == TO_BLOCK)
        assert rows[1][0] == pytest.approx(second["start"] / ds.fps)  # the leaf's first frame
        assert [c["description"] for c in episode["tree"]["children"]] == [TO_TABLE, TO_BLOCK]
        assert "check_on_top_of" in episode["tree"]["check_code"]
    assert [e["llm"]["requests"] for e in episodes] == [len(replies), 0]
    card = _card_rows(root)
    assert card["planner"].startswith("LLM") and card["LLM model"] == "scripted"
    assert card["LLM cache hit rate"] == f"50.0 % of {2 * len(replies)}"
    assert card["LLM requests sent"] == str(len(replies))
    assert (tmp_path / "ds.llm_cache").is_dir() and not (tmp_path / "ds.work").exists()
    first = _actions(ds)

    server.close()
    run = _explore(*args, "--offline=true", "--overwrite=true")
    assert run.returncode == 0, run.stderr[-3000:]
    replay = _load(root)
    np.testing.assert_array_equal(_actions(replay), first)
    assert _labels(replay) == labels
    card = _card_rows(root)
    assert card["LLM cache hit rate"] == f"100.0 % of {2 * len(replies)}" and card["LLM requests sent"] == "0"


# ---------------------------------------------------------------- several tasks
@pytest.mark.slow
def test_several_tasks_fill_one_dataset_in_order_across_workers(tmp_path):
    root = tmp_path / "ds"
    tasks = ["catapult_closest", "catapult_middle"]
    args = [
        f"--env.task={','.join(tasks)}",
        "--env.robot=panda",
        "--env.obs_type=state",
        "--dataset.num_episodes=1",
        "--dataset.repo_id=local/explored",
        f"--dataset.root={root}",
        "--max_attempts=1",
        "--keep_failures=true",  # both written whatever the outcome: the order is what is checked
        "--num_workers=2",
    ]
    run = _explore(*args)
    assert run.returncode == 0, run.stderr[-3000:]
    ds = _load(root)
    episodes = _episodes(root)
    assert [e["task"] for e in episodes] == tasks
    starts = ds.meta.episodes["dataset_from_index"]
    assert [ds[int(s)]["task"] for s in starts] == [get_task_class(t).instruction for t in tasks]
    for task, episode, rows in zip(tasks, episodes, _labels(ds), strict=True):
        assert episode["tree"] == plan_for(task).to_dict()
        ran = [text for _, text in rows]
        assert ran == [text for _, text in leaf_labels(episode["subtasks"])]
        leaves = [split_state_phrase(n.description)[1] for n in plan_for(task).walk() if n.action]
        assert ran[: len(leaves)] == leaves
    card = _card_rows(root)
    for task, episode in zip(tasks, episodes, strict=True):
        assert card[f"{task}: successes / attempts"] == f"{int(episode['task_success'])} / 1"
    assert card["episodes per task"] == "1"
    assert not (tmp_path / "ds.work").exists()
