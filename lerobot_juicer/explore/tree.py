"""The task tree exploration runs: nodes with a description and a success check, leaves with an action.

A node's description keeps its "with ..." state phrase ("with the drawer opened, move the crayon box
into the drawer"): it is the sub-task label of the frames the node covers. An inner node runs its
children in order; a leaf runs its `Action`, one of the kinds in `ACTION_KINDS`, whose arguments are
state-API names (with spaces). Every node is checked on (its initial state, the state after it ran).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lerobot_juicer.envs.state_api import EnvState

SuccessCheck = Callable[["EnvState", "EnvState"], bool]


@dataclass(frozen=True)
class ActionKind:
    name: str
    args: tuple[str, ...]
    summary: str


ACTION_KINDS: dict[str, ActionKind] = {}


def register_action_kind(name: str, args: tuple[str, ...], summary: str) -> ActionKind:
    kind = ActionKind(name, tuple(args), summary)
    ACTION_KINDS[name] = kind
    return kind


register_action_kind("pick_place", ("pick", "place"), "grasp a free object and set it down on a link")
register_action_kind("grasp", ("link",), "grasp a link and lift it")
register_action_kind("open", ("link",), "grasp a part and move its joint to the top of its range")
register_action_kind("close", ("link",), "grasp a part and move its joint to the bottom of its range")
register_action_kind("press", ("link",), "push a part along its joint to the top of its range, ungrasped")


@dataclass(frozen=True)
class Action:
    """A primitive for a leaf: `kind` from `ACTION_KINDS`, `args` its named state-API names."""

    kind: str
    args: dict[str, str]

    def __post_init__(self):
        if self.kind not in ACTION_KINDS:
            raise ValueError(f"unknown action kind {self.kind!r}; choose one of: {', '.join(ACTION_KINDS)}")
        want = ACTION_KINDS[self.kind].args
        if set(self.args) != set(want):
            raise ValueError(
                f"action {self.kind!r} takes arguments {', '.join(want)}; got {', '.join(self.args) or 'none'}"
            )
        bad = [k for k, v in self.args.items() if not isinstance(v, str) or not v.strip()]
        if bad:
            raise ValueError(f"action {self.kind!r}: argument {bad[0]!r} must be a non-empty name")

    def names(self) -> list[str]:
        return [self.args[k] for k in ACTION_KINDS[self.kind].args]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "args": dict(self.args)}


@dataclass
class TaskNode:
    """A (sub-)task: an inner node has `children`, a leaf an `action`; never both, never neither."""

    description: str
    check: SuccessCheck
    check_code: str | None = None
    children: list[TaskNode] = field(default_factory=list)
    action: Action | None = None

    def __post_init__(self):
        if not self.description.strip():
            raise ValueError("a task node needs a description")
        if not callable(self.check):
            raise ValueError(f"task node {self.description!r}: check must be callable")
        if bool(self.children) == (self.action is not None):
            raise ValueError(
                f"task node {self.description!r} needs either children or an action, "
                f"got {len(self.children)} children and {'an' if self.action else 'no'} action"
            )

    def walk(self) -> Iterator[TaskNode]:
        """This node and its descendants in pre-order (the order they run in)."""
        yield self
        for child in self.children:
            yield from child.walk()

    def names(self) -> list[str]:
        """Every state-API name the tree's actions use, first use first."""
        return list(dict.fromkeys(n for node in self.walk() if node.action for n in node.action.names()))

    def to_dict(self) -> dict[str, Any]:
        """The tree as JSON-able data (episode metadata): descriptions, check code, actions."""
        out: dict[str, Any] = {"description": self.description, "check_code": self.check_code}
        if self.action is not None:
            out["action"] = self.action.to_dict()
        else:
            out["children"] = [c.to_dict() for c in self.children]
        return out
