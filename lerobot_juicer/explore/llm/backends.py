"""The backend registry, filled by importing each backend module, and `make_llm`."""

from __future__ import annotations

from pathlib import Path

from lerobot_juicer.explore.cache import ResponseCache
from lerobot_juicer.explore.llm import hf_inference, openai_backend, oracle, transformers_backend  # noqa: F401
from lerobot_juicer.explore.llm.base import BACKENDS, LLMBackend
from lerobot_juicer.explore.llm.config import LLMConfig


def make_llm(
    config: LLMConfig, cache: ResponseCache | str | Path | None = None, *, offline: bool = False
) -> LLMBackend:
    """The configured backend; `cache` is a `ResponseCache` or the folder for one (`offline` applies)."""
    if cache is not None and not isinstance(cache, ResponseCache):
        cache = ResponseCache(cache, offline=offline)
    return BACKENDS[config.backend](config, cache)
