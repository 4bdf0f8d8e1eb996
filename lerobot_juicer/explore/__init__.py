"""`juicer-explore`: LLM-guided data generation (ScalingUp's explorer): LLM backends with an on-disk
reply cache, defensive reply parsers, and the sandbox that runs LLM-written success checks."""

from lerobot_juicer.explore.cache import CacheMissError, ResponseCache
from lerobot_juicer.explore.errors import LLMError, LLMReplyError, LLMUnreachableError
from lerobot_juicer.explore.llm import LLMBackend, LLMConfig, make_llm
from lerobot_juicer.explore.sandbox import (
    SuccessCheck,
    SuccessCheckError,
    UnsafeSuccessCode,
    compile_success_check,
)

__all__ = [
    "CacheMissError",
    "LLMBackend",
    "LLMConfig",
    "LLMError",
    "LLMReplyError",
    "LLMUnreachableError",
    "ResponseCache",
    "SuccessCheck",
    "SuccessCheckError",
    "UnsafeSuccessCode",
    "compile_success_check",
    "make_llm",
]
