"""Success checks built from the state API's predicates: callables that also print as success code.

A hand-written check and the code an LLM would write for it come from one description, so the two
cannot drift apart: `Holds("check_inside", "toy", "left bin")` is called as `check(init, final)` and
renders as `check_inside(final_state, "toy", "left bin")`; `AllOf` and `Not` combine them, and
`success_code` wraps one into `def <name>(init_state, final_state): return ...`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from lerobot_juicer.envs import state_api

if TYPE_CHECKING:
    from lerobot_juicer.envs.state_api import EnvState

# The predicates a check may call: ScalingUp's advertised five and the opened/closed aliases.
PREDICATES = {
    name: getattr(state_api, name)
    for name in (
        "check_contact",
        "check_activated",
        "check_deactivated",
        "check_opened",
        "check_closed",
        "check_on_top_of",
        "check_inside",
    )
}
STATES = ("init_state", "final_state")


@dataclass(frozen=True)
class Holds:
    """A state-API predicate on names, evaluated on the final state (or the initial one)."""

    predicate: str
    names: tuple[str, ...]
    state: str = "final_state"

    def __init__(self, predicate: str, *names: str, state: str = "final_state"):
        if predicate not in PREDICATES:
            raise ValueError(f"unknown predicate {predicate!r}; choose one of: {', '.join(PREDICATES)}")
        if state not in STATES:
            raise ValueError(f"unknown state {state!r}; choose one of: {', '.join(STATES)}")
        object.__setattr__(self, "predicate", predicate)
        object.__setattr__(self, "names", tuple(names))
        object.__setattr__(self, "state", state)

    def __call__(self, init_state: EnvState, final_state: EnvState) -> bool:
        state = final_state if self.state == "final_state" else init_state
        return bool(PREDICATES[self.predicate](state, *self.names))

    def code(self) -> str:
        args = ", ".join([self.state, *(_quote(n) for n in self.names)])
        return f"{self.predicate}({args})"


@dataclass(frozen=True)
class AllOf:
    parts: tuple

    def __init__(self, *parts):
        if not parts:
            raise ValueError("AllOf needs at least one check")
        object.__setattr__(self, "parts", tuple(parts))

    def __call__(self, init_state: EnvState, final_state: EnvState) -> bool:
        return all(p(init_state, final_state) for p in self.parts)

    def code(self) -> str:
        return " and ".join(_grouped(p) for p in self.parts)


@dataclass(frozen=True)
class Not:
    part: object

    def __call__(self, init_state: EnvState, final_state: EnvState) -> bool:
        return not self.part(init_state, final_state)

    def code(self) -> str:
        return f"not {_grouped(self.part)}"


def _quote(name: str) -> str:
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _grouped(check) -> str:
    return f"({check.code()})" if isinstance(check, AllOf) and len(check.parts) > 1 else check.code()


def success_code(name: str, check) -> str:
    """The check as the function an LLM writes: `def name(init_state, final_state): return ...`."""
    if not name.isidentifier():
        raise ValueError(f"success function name {name!r} is not a Python identifier")
    return f"def {name}(init_state, final_state):\n    return {check.code()}\n"
