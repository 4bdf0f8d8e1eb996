"""The interface every backend shares: `complete`, `ask` (complete + parse) and `choose`, with caching
and retries done here once; a backend only sends one request (`_complete`, `_choose`)."""

from __future__ import annotations

import abc
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from lerobot_juicer.explore.cache import ResponseCache
from lerobot_juicer.explore.errors import LLMError, LLMReplyError, TransientLLMError
from lerobot_juicer.explore.llm.choice import best_option, check_options, parse_choice
from lerobot_juicer.explore.llm.config import LLMConfig

T = TypeVar("T")
MAX_BACKOFF_S = 60.0
BACKENDS: dict[str, type[LLMBackend]] = {}


def register_backend(name: str) -> Callable[[type[LLMBackend]], type[LLMBackend]]:
    def register(cls: type[LLMBackend]) -> type[LLMBackend]:
        if name in BACKENDS:
            raise ValueError(f"LLM backend {name!r} is registered twice")
        cls.name = name
        BACKENDS[name] = cls
        return cls

    return register


@dataclass(frozen=True)
class Sampling:
    """How one attempt samples: attempt 0 as configured, retries of malformed replies hotter, seeded."""

    attempt: int
    temperature: float
    seed: int

    @classmethod
    def for_attempt(cls, config: LLMConfig, attempt: int) -> Sampling:
        temperature = (
            config.temperature if attempt == 0 else max(config.temperature, config.retry_temperature)
        )
        return cls(attempt, temperature, config.seed + attempt)


@dataclass
class LLMStats:
    requests: int = 0  # requests that reached the model (cache hits excluded)
    transient_retries: int = 0  # retries after 429, 5xx, time-outs
    malformed: int = 0  # replies not in format (each one retried while retries are left)


class LLMBackend(abc.ABC):
    """One LLM, asked through `complete`, `ask` and `choose`; replies cached in `cache` when given."""

    name: ClassVar[str]

    def __init__(self, config: LLMConfig, cache: ResponseCache | None = None):
        self.config = config
        self.cache = cache
        self.stats = LLMStats()

    def complete(self, prompt: str, *, max_tokens: int, stop: Sequence[str] | None = None) -> str:
        """The model's continuation of (or, with `api=chat`, reply to) `prompt`, without the stop string."""
        return self._completion(prompt, max_tokens, stop, Sampling.for_attempt(self.config, 0))

    def ask(
        self, prompt: str, parse: Callable[[str], T], *, max_tokens: int, stop: Sequence[str] | None = None
    ) -> T:
        """`parse(complete(...))`; a reply that `parse` rejects with `LLMReplyError` is asked again."""
        last: LLMReplyError | None = None
        for attempt in range(self.config.max_retries + 1):
            text = self._completion(prompt, max_tokens, stop, Sampling.for_attempt(self.config, attempt))
            try:
                return parse(text)
            except LLMReplyError as error:
                self.stats.malformed += 1
                last = error
        raise LLMReplyError(f"{self.config.max_retries + 1} replies were not in format; last: {last.reason}")

    def choose(self, prompt: str, options: Sequence[str]) -> str:
        """The option the model prefers as the answer to `prompt`: exactly one of `options`.

        Scored by log-probabilities where the backend has them, else asked as a constrained answer; a
        reply that is not exactly one option is malformed and asked again, up to `max_retries`.
        """
        options = check_options(options)
        if len(options) == 1:
            return options[0]
        last = ""
        for attempt in range(self.config.max_retries + 1):
            sampling = Sampling.for_attempt(self.config, attempt)
            request = {"call": "choose", "prompt": prompt, "options": options, "attempt": attempt}
            reply = self._cached(request, lambda s=sampling: self._choose(prompt, options, s))
            if reply["method"] == "logprobs":
                return best_option(reply["scores"], options)
            try:
                return parse_choice(reply["reply"], options)
            except LLMReplyError as error:
                self.stats.malformed += 1
                last = error.reason
        raise LLMReplyError(f"{self.config.max_retries + 1} replies named none of the options; last: {last}")

    def _completion(
        self, prompt: str, max_tokens: int, stop: Sequence[str] | None, sampling: Sampling
    ) -> str:
        if not max_tokens > 0:
            raise ValueError(f"max_tokens must be positive, got {max_tokens}")
        max_tokens = min(max_tokens, self.config.max_new_tokens)
        stop = list(stop) if stop else None
        request = {
            "call": "complete",
            "prompt": prompt,
            "max_tokens": max_tokens,
            "stop": stop,
            "attempt": sampling.attempt,
        }
        return self._cached(request, lambda: self._complete(prompt, max_tokens, stop, sampling))

    def _cached(self, request: dict[str, Any], fetch: Callable[[], Any]) -> Any:
        request = {**request, **self.config.identity()}
        if self.cache is not None:
            reply = self.cache.get(request)
            if reply is not None:
                return reply
        reply = self._with_retries(fetch)
        if self.cache is not None:
            self.cache.put(request, reply)
        return reply

    def _with_retries(self, fetch: Callable[[], Any]) -> Any:
        for attempt in range(self.config.max_retries + 1):
            self.stats.requests += 1
            try:
                return fetch()
            except TransientLLMError as error:
                if attempt == self.config.max_retries:
                    raise LLMError(f"{self.name}: gave up after {attempt + 1} tries: {error}") from None
                self.stats.transient_retries += 1
                time.sleep(min(self.config.backoff_s * 2**attempt, MAX_BACKOFF_S))
        raise AssertionError("unreachable")

    @abc.abstractmethod
    def _complete(self, prompt: str, max_tokens: int, stop: list[str] | None, sampling: Sampling) -> str:
        """One request's text ("" when the server sent none); raise `TransientLLMError` to retry."""

    @abc.abstractmethod
    def _choose(self, prompt: str, options: list[str], sampling: Sampling) -> dict[str, Any]:
        """`{"method": "logprobs", "scores": [...]}` (one per option) or `{"method": "constrained",
        "reply": <the raw reply>}`; the base class turns either into the answer."""
