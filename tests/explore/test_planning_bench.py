"""The planning benchmark's scoring (`benchmarks/explore_planning.py`): the oracle scores 100 % against
its own truth, and wrong checks and plans, of the kinds small models write, score lower."""

import pytest

from benchmarks import explore_planning as bench
from lerobot_juicer.envs.env import JuicerEnv

TASKS = ("mailbox", "drawer_crayon_box_top")


@pytest.fixture(scope="module")
def scenes():
    """task -> (oracle sample, truth states, oracle leaves), panda at seed 0 as the benchmark runs."""
    out = {}
    for task in TASKS:
        env = JuicerEnv(task=task, robot="panda", obs_type="state")
        env.reset(seed=0)
        sample = bench.oracle_sample(task, env.state())
        out[task] = (sample, bench.truths_of(task, env), sample.leaves)
        env.close()
    return out


def _code(body: str) -> str:
    return f"def f(init_state, final_state):\n    return {body}"


def test_truth_states_have_both_answers_and_near_misses(scenes):
    _, truths, _ = scenes["mailbox"]
    assert [t.solved for t in truths] == [False, True, False, False, False]
    _, truths, _ = scenes["drawer_crayon_box_top"]
    assert {t.label: t.solved for t in truths}["in the open top drawer"] is False
    assert sum(t.solved for t in truths) == 1


def test_the_oracle_scores_full_marks(scenes):
    rows = bench.score_all(
        [s for s, _, _ in scenes.values()],
        {t: truths for t, (_, truths, _) in scenes.items()},
        {t: leaves for t, (_, _, leaves) in scenes.items()},
    )
    summary = bench.summarize(rows)
    assert summary["planning_accuracy"] == summary["success_code_accuracy"] == 100.0
    assert summary["code_compiled"] == summary["mean_leaf_score"] == summary["grounded_names"] == 100.0
    assert all(all(r["code"]["agrees"].values()) for r in rows)


def test_checks_that_forget_a_condition_or_are_refused_score_lower(scenes):
    sample, truths, _ = scenes["drawer_crayon_box_top"]
    names = truths[0].init.names()
    assert bench.score_code(sample.code, names, truths).status == "correct"
    no_close = bench.score_code(_code('check_inside(final_state, "crayon box", "top drawer")'), names, truths)
    assert no_close.status == "wrong" and no_close.agrees == {
        "reset": True,
        "in the shut top drawer": True,
        "in the open top drawer": False,
        "in the shut bottom drawer": True,
    }
    assert bench.score_code(_code("True"), names, truths).status == "wrong"
    refused = bench.score_code("import os\n" + _code("True"), names, truths)
    assert (
        refused.status == "refused" and not refused.compiled and "one function definition" in refused.reason
    )
    unknown = bench.score_code(_code('check_closed(final_state, "fridge")'), names, truths)
    assert unknown.status == "refused"
    assert bench.score_code(None, names, truths).status == "missing"


def test_plans_missing_a_step_reordered_or_misgrounded_score_lower(scenes):
    _, _, truth = scenes["mailbox"]
    assert bench.score_plan(truth, truth) == bench.PlanScore(True, 1.0, 1.0)
    no_close = bench.score_plan(truth[:3], truth)
    assert not no_close.exact and no_close.leaf_score == pytest.approx(3 / 4) and no_close.names == 1.0
    swapped = bench.score_plan([truth[1], truth[0], *truth[2:]], truth)
    assert not swapped.exact and swapped.leaf_score == pytest.approx(3 / 4)
    grounded_wrong = [["pick_place", "mailbox", "amazon package"]]
    wrong = bench.score_plan(grounded_wrong, truth)
    assert (
        not wrong.exact and wrong.leaf_score == 0.0 and wrong.names == 2 / 4
    )  # package and mailbox of 4 names
    assert bench.score_plan(None, truth) == bench.PlanScore(False, 0.0, 0.0)
    with pytest.raises(ValueError, match="no leaves"):
        bench.score_plan(truth, [])


def test_a_wrong_sample_lowers_the_summary(scenes):
    sample, truths, truth = scenes["mailbox"]
    wrong = bench.PlanSample("mailbox", sample.description, _code("True"), truth[:2])
    rows = bench.score_all([sample, wrong], {"mailbox": truths}, {"mailbox": truth})
    summary = bench.summarize(rows)
    assert summary["planning_accuracy"] == summary["success_code_accuracy"] == 50.0
    assert summary["code_compiled"] == 100.0 and summary["mean_leaf_score"] == 75.0
