"""The LLM planner against a scripted OpenAI-compatible server: the tree it builds from the replies, the
sandbox between the model's code and the state, and malformed replies asked again."""

import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.explore.errors import LLMReplyError
from lerobot_juicer.explore.llm import LLMConfig, make_llm
from lerobot_juicer.explore.planner import LLMPlanner, PlannerConfig

INSTRUCTION = "move the crayon box into the top drawer"
OPEN = "open the top drawer"
MOVE = "with the top drawer opened, move the crayon box into the top drawer"
CLOSE = "with the crayon box in the top drawer, close the top drawer"


@pytest.fixture(scope="module")
def drawer_state():
    env = JuicerEnv(task="drawer_crayon_box_top", obs_type="state")
    env.reset(seed=0)
    return env.state()


def _planner(server, tmp_path, **planner):
    config = LLMConfig(backend="openai", api_base=server.api_base, model_id="scripted", max_retries=1)
    return LLMPlanner(make_llm(config, tmp_path / "cache"), PlannerConfig(**planner))


def _leaf(rewrite, code, part, *choices):
    return [
        f"reasoning: specific.\nanswer: {rewrite}",
        code,
        "reasoning: one thing moves.\nanswer: one",
        part,
        *choices,
    ]


def test_the_planner_builds_scalingups_drawer_tree(server, tmp_path, drawer_state):
    server.queue(
        f"reasoning: named.\nanswer: {INSTRUCTION}",
        ' crayon_in_closed_top_drawer(init_state, final_state):\n    return check_inside(final_state, "crayon box",'
        ' "top drawer") and check_deactivated(final_state, "top drawer")',
        "reasoning: the drawer opens and closes.\nanswer: multiple",
        f"reasoning: open, move, close.\nanswer:\n1. {OPEN}\n2. {MOVE}\n3. {CLOSE}",
        *_leaf(
            OPEN,
            ' f(init_state, final_state):\n    return check_activated(final_state, "top drawer")',
            "top drawer handle",
            "open",
        ),
        *_leaf(
            "move the crayon box into the top drawer",
            ' f(init_state, final_state):\n    return check_inside(final_state, "crayon box", "top drawer")',
            "crayon box",
            "crayon box",
            "top drawer",
        ),
        *_leaf(
            "close the top drawer",
            ' f(init_state, final_state):\n    return check_deactivated(final_state, "top drawer")',
            "top drawer handle",
            "close",
        ),
    )
    root = _planner(server, tmp_path, max_depth=1).plan(INSTRUCTION, drawer_state)
    assert [c.description for c in root.children] == [OPEN, MOVE, CLOSE]
    assert [c.action.to_dict() for c in root.children] == [
        {"kind": "open", "args": {"link": "top drawer handle"}},
        {"kind": "pick_place", "args": {"pick": "crayon box", "place": "top drawer"}},
        {"kind": "close", "args": {"link": "top drawer handle"}},
    ]
    # The inferred checks read the real state: at reset the drawer is shut and the box on the table.
    assert [c.check(drawer_state, drawer_state) for c in root.children] == [False, False, True]
    assert root.check(drawer_state, drawer_state) is False
    assert "check_inside" in root.check_code
    assert not server.replies  # every queued reply was asked for, no more


def test_unsafe_success_code_is_refused_and_asked_again(server, tmp_path, drawer_state):
    planner = _planner(server, tmp_path, max_depth=0)
    server.queue(
        "reasoning: named.\nanswer: open the top drawer",
        " f(init_state, final_state):\n    return ().__class__.__mro__ is None",
        ' f(init_state, final_state):\n    return check_activated(final_state, "top drawer")',
        "top drawer handle",
        "open",
    )
    node = planner.plan("open the top drawer", drawer_state)
    assert node.action.to_dict() == {"kind": "open", "args": {"link": "top drawer handle"}}
    assert planner.llm.stats.malformed == 1


def test_a_model_that_never_answers_in_format_fails_with_the_reason(server, tmp_path, drawer_state):
    planner = _planner(server, tmp_path, max_depth=0)
    server.queue("I am not sure what you mean.", "Could you say it again?")
    with pytest.raises(LLMReplyError, match="not in format"):
        planner.plan("open the top drawer", drawer_state)


def test_a_choice_outside_the_scene_is_malformed(server, tmp_path, drawer_state):
    planner = _planner(server, tmp_path, max_depth=0)
    server.queue(
        "reasoning: named.\nanswer: open the top drawer",
        ' f(init_state, final_state):\n    return check_activated(final_state, "top drawer")',
        "the blue fridge door",
        "the blue fridge door",
    )
    with pytest.raises(LLMReplyError, match="named none of the options"):
        planner.plan("open the top drawer", drawer_state)
