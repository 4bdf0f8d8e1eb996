"""LLM backends behind one interface (`LLMBackend.complete` / `ask` / `choose`), chosen by `--llm.*`."""

from lerobot_juicer.explore.llm.backends import make_llm
from lerobot_juicer.explore.llm.base import BACKENDS, LLMBackend, LLMStats, Sampling, register_backend
from lerobot_juicer.explore.llm.config import LLMConfig

__all__ = ["BACKENDS", "LLMBackend", "LLMConfig", "LLMStats", "Sampling", "make_llm", "register_backend"]
