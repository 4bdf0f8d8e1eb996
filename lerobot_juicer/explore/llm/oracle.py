"""`--llm.backend=oracle`: no LLM. The explorer's oracle planner answers from the task's hand-written
plan and check, so no prompt should ever reach this backend; one that does is a bug and raises."""

from __future__ import annotations

from typing import Any

from lerobot_juicer.explore.errors import LLMError
from lerobot_juicer.explore.llm.base import LLMBackend, Sampling, register_backend


@register_backend("oracle")
class OracleBackend(LLMBackend):
    """Refuses every prompt, before the cache is looked at."""

    def complete(self, prompt: str, *, max_tokens: int, stop=None) -> str:
        raise self._refusal(prompt)

    def ask(self, prompt: str, parse, *, max_tokens: int, stop=None):
        raise self._refusal(prompt)

    def choose(self, prompt: str, options) -> str:
        raise self._refusal(prompt)

    def _complete(self, prompt: str, max_tokens: int, stop: list[str] | None, sampling: Sampling) -> str:
        raise self._refusal(prompt)

    def _choose(self, prompt: str, options: list[str], sampling: Sampling) -> dict[str, Any]:
        raise self._refusal(prompt)

    @staticmethod
    def _refusal(prompt: str) -> LLMError:
        first = prompt.strip().splitlines()[0][:60] if prompt.strip() else ""
        return LLMError(
            f"a prompt ({first!r}...) reached --llm.backend=oracle, which has no LLM: the oracle planner "
            "answers from the task's hand-written plan; pick another --llm.backend to ask a model"
        )
