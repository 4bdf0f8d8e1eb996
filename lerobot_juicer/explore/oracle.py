"""Hand-written task trees for the tabletop tasks: what a perfect planner would say (no LLM).

Each plan is the decomposition ScalingUp's own examples give (§4.1 of the reference): sub-tasks
with "with ..." state phrases, one primitive per leaf, checks written with the state API (and printed
as the success code an LLM would write, `checks.success_code`). The root's check is the task's own
success condition. Plans are registered by task name; a plan for a task whose domain has not been
registered with the env is kept but not offered.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING

from lerobot_juicer.explore.checks import AllOf, Holds, success_code
from lerobot_juicer.explore.tree import Action, TaskNode

if TYPE_CHECKING:
    from lerobot_juicer.envs.state_api import EnvState

PLANS: dict[str, Callable[[str], TaskNode]] = {}  # task name -> plan(instruction)


def register_plan(task: str):
    """Decorator: `plan(instruction) -> TaskNode` is the hand-written tree of `task`."""

    def wrap(plan: Callable[[str], TaskNode]) -> Callable[[str], TaskNode]:
        PLANS[task] = plan
        return plan

    return wrap


def tasks_with_plans() -> list[str]:
    """Registered env tasks that have a plan, in registration order."""
    from lerobot_juicer.envs.tasks.base import TASKS

    return [t for t in TASKS if t in PLANS]


def plan_for(task: str, scene: EnvState | None = None) -> TaskNode:
    """The hand-written tree of `task`; with `scene`, every name it uses is checked against it.

    Raises:
        ValueError: no plan for `task` (the message lists the tasks with plans), or a name the scene lacks.
    """
    from lerobot_juicer.envs.tasks.base import TASKS

    if task not in PLANS or task not in TASKS:
        raise ValueError(
            f"no oracle plan for task {task!r}; plans exist for: {', '.join(tasks_with_plans())}"
        )
    root = PLANS[task](TASKS[task].instruction)
    if scene is not None:
        for name in root.names():
            scene.index.resolve(name)
    return root


def function_name(description: str) -> str:
    """A Python name for a description's success function ("with the lid opened, ..." -> with_the_lid_...)."""
    words = re.sub(r"[^0-9a-z]+", "_", description.lower()).strip("_")
    return (words or "success")[:60].rstrip("_")


def node(description: str, check, *, action: Action | None = None, children=()) -> TaskNode:
    return TaskNode(
        description, check, success_code(function_name(description), check), list(children), action
    )


def pick_place(pick: str, place: str) -> Action:
    return Action("pick_place", {"pick": pick, "place": place})


def on_link(kind: str, link: str) -> Action:
    return Action(kind, {"link": link})


# ---------------------------------------------------------------- balance
@register_plan("balance")
def _balance(instruction: str) -> TaskNode:
    on_block = Holds("check_on_top_of", "school bus toy", "red block")
    return node(instruction, on_block, action=pick_place("school bus toy", "red block"))


# ---------------------------------------------------------------- catapult
def _catapult(target: str) -> Callable[[str], TaskNode]:
    def plan(instruction: str) -> TaskNode:
        in_box = Holds("check_inside", "yellow block", f"{target} box")
        on_arm = Holds("check_on_top_of", "yellow block", "catapult arm")
        shoot = f"with the yellow block on the catapult arm, press the button to shoot the block into the {target} box"
        return node(
            instruction,
            in_box,
            children=[
                node(
                    "move the yellow block onto the catapult arm",
                    on_arm,
                    action=pick_place("yellow block", "catapult arm"),
                ),
                node(shoot, in_box, action=on_link("press", "button")),
            ],
        )

    return plan


for _target in ("closest", "middle", "furthest"):
    register_plan(f"catapult_{_target}")(_catapult(_target))


# ---------------------------------------------------------------- transport
@register_plan("transport")
def _transport(instruction: str) -> TaskNode:
    return node(instruction, Holds("check_inside", "toy", "left bin"), action=pick_place("toy", "left bin"))


# ---------------------------------------------------------------- mailbox
@register_plan("mailbox")
def _mailbox(instruction: str) -> TaskNode:
    package_in = Holds("check_inside", "amazon package", "mailbox")
    flag_up = Holds("check_activated", "mailbox flag")
    lid_open = Holds("check_activated", "mailbox lid")
    lid_closed = Holds("check_deactivated", "mailbox lid")
    return node(
        instruction,
        AllOf(Holds("check_deactivated", "mailbox"), package_in, flag_up),
        children=[
            node("open the mailbox lid", lid_open, action=on_link("open", "mailbox lid handle")),
            node(
                "with the mailbox lid opened, move the amazon package into the mailbox",
                package_in,
                action=pick_place("amazon package", "mailbox"),
            ),
            node(
                "with the amazon package in the mailbox, raise the mailbox flag",
                flag_up,
                action=on_link("open", "mailbox flag"),
            ),
            node(
                "with the amazon package in the mailbox and the mailbox flag raised, close the mailbox lid",
                lid_closed,
                action=on_link("close", "mailbox lid handle"),
            ),
        ],
    )


# ---------------------------------------------------------------- drawer
DRAWER_OBJECTS = ("vitamin bottle", "purple pencilcase", "crayon box", "horse toy")
DRAWERS = ("top", "middle", "bottom")


def _drawer(obj: str, level: str) -> Callable[[str], TaskNode]:
    drawer, handle = f"{level} drawer", f"{level} drawer handle"

    def plan(instruction: str) -> TaskNode:
        inside = Holds("check_inside", obj, drawer)
        closed = Holds("check_closed", drawer)
        return node(
            instruction,
            AllOf(inside, closed),
            children=[
                node(f"open the {drawer}", Holds("check_opened", drawer), action=on_link("open", handle)),
                node(
                    f"with the {drawer} opened, move the {obj} into the {drawer}",
                    inside,
                    action=pick_place(obj, drawer),
                ),
                node(
                    f"with the {obj} in the {drawer}, close the {drawer}",
                    AllOf(inside, closed),
                    action=on_link("close", handle),
                ),
            ],
        )

    return plan


for _obj in DRAWER_OBJECTS:
    for _level in DRAWERS:
        register_plan(f"drawer_{_obj.replace(' ', '_')}_{_level}")(_drawer(_obj, _level))
