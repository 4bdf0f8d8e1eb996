"""The hand-written plans: their structure, their checks against the tasks' own, oracle runs per robot."""

import ast

import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.tasks.base import TASKS
from lerobot_juicer.explore.checks import PREDICATES, AllOf, Holds, Not, success_code
from lerobot_juicer.explore.executor import ExploreProducer
from lerobot_juicer.explore.oracle import PLANS, plan_for, tasks_with_plans
from lerobot_juicer.explore.skills import SKILLS

ROBOTS = ("so100", "so101", "koch", "panda")


def _run_code(code: str, init, final) -> bool:
    """The printed success function, executed (our own text) with the state API's predicates."""
    namespace = dict(PREDICATES)
    exec(compile(code, "<success>", "exec"), namespace)  # noqa: S102
    name = ast.parse(code).body[0].name
    return namespace[name](init, final)


def test_unknown_tasks_list_the_tasks_with_plans():
    with pytest.raises(ValueError, match="no oracle plan for task 'juggle'.*balance"):
        plan_for("juggle")
    assert "balance" in tasks_with_plans()
    assert set(tasks_with_plans()) <= set(TASKS)


@pytest.mark.parametrize("task", sorted(PLANS))
def test_every_plan_is_a_tree_of_known_skills_with_state_phrases_and_code(task):
    root = PLANS[task]("the instruction")
    for node in root.walk():
        ast.parse(node.check_code)
        assert node.check_code.startswith("def ") and "(init_state, final_state):" in node.check_code
        if node.action is not None:
            assert node.action.kind in SKILLS
    for later in root.children[1:]:  # each step after the first says what holds before it
        assert later.description.startswith("with "), later.description


def test_checks_print_as_the_code_they_run():
    check = AllOf(Holds("check_inside", "toy", 'left "bin"'), Not(Holds("check_contact", "toy", "robot")))
    code = success_code("toy_in_bin", check)
    assert code == (
        "def toy_in_bin(init_state, final_state):\n"
        '    return check_inside(final_state, "toy", "left \\"bin\\"") and not check_contact(final_state, "toy", "robot")\n'
    )
    with pytest.raises(ValueError, match="unknown predicate 'check_near'.*check_inside"):
        Holds("check_near", "toy", "bin")


def _bus_on_block(env: JuicerEnv):
    """A solved balance state: the bus set flat on the block, settled for a moment."""
    joint = env.model.joint("part/school_bus_toy")
    block = env.data.body("part/red_block").xpos
    s = env.task_impl.scale
    adr = joint.qposadr[0]
    env.data.qpos[adr : adr + 7] = [*block[:2], block[2] + s * (0.02 + 0.0285), 1, 0, 0, 0]
    env.data.qvel[joint.dofadr[0] : joint.dofadr[0] + 6] = 0
    mujoco.mj_forward(env.model, env.data)
    for _ in range(20):
        mujoco.mj_step(env.model, env.data)
    return env.state()


@pytest.mark.parametrize("robot", ROBOTS)
def test_plans_name_what_each_robots_scene_has_and_root_checks_agree_with_the_task(robot):
    for task in tasks_with_plans():
        env = JuicerEnv(task=task, robot=robot, obs_type="state")
        env.reset(seed=0)
        init = env.state()
        root = plan_for(task, init)  # every name resolves in this scene
        states = [init] + ([_bus_on_block(env)] if task == "balance" else [])
        for final in states:
            truth = all(env.task_impl.conditions(final))
            assert root.check(init, final) == truth
            assert _run_code(root.check_code, init, final) == truth
        if task == "balance":
            assert root.check(init, states[-1])  # the constructed state is a solved one


@pytest.mark.slow
@pytest.mark.timeout(1800)  # ten episodes
@pytest.mark.parametrize("robot", ["panda", "so100"])
def test_oracle_balances_the_bus_on_most_seeds(robot, balance_envs):
    """Seeds 0-9 of the oracle plan with verify & retry (measured 10/10 on both arms)."""
    producer = ExploreProducer()
    episodes = [producer(balance_envs[robot], seed) for seed in range(10)]
    wins = sum(e.success for e in episodes)
    assert wins >= 9, [e.metadata.get("failure_reason") for e in episodes]
    for e in episodes:
        times = np.array([f.sim_state[0] for f in e.frames])
        assert np.all(np.diff(times) > 0)


# One task per domain (the README's oracle table has every task × robot), on the SO-100 but for the
# mailbox, whose lid handle the 5-DoF arms do not yet grasp reliably. Each must solve its task.
SUBSET = (
    ("balance", "so100"),
    ("transport", "so100"),
    ("mailbox", "panda"),
    ("drawer_vitamin_bottle_top", "so100"),
)


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize(("task", "robot"), SUBSET)
def test_oracle_solves_one_task_per_domain(task, robot):
    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    episode = ExploreProducer()(env, seed=0)
    reason = episode.metadata.get("failure_reason")
    assert episode.success, reason
    assert episode.metadata["inferred_success"]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_oracle_loads_the_catapult_and_fires_it_on_most_seeds():
    """The throw lands where the placement on the arm happened to put the block (ScalingUp's plan says
    no more), so what the oracle must do is load the arm and fire the shot: measured on seeds 0-9 of the
    SO-100, 7 of 10 load the block and fire."""
    env = JuicerEnv(task="catapult_closest", robot="so100", obs_type="state")
    outcomes = []
    for seed in range(10):
        episode = ExploreProducer()(env, seed=seed)
        loaded = episode.metadata["subtasks"][1]
        assert loaded["description"].startswith("move the yellow block onto")
        outcomes.append(loaded["success"] and env.task_impl.fired_at > 0.0)
    assert sum(outcomes) >= 6, outcomes
