"""`juicer-explore`: ScalingUp's LLM-guided data generation. An LLM (`llm`, replies cached on disk by
`cache`, parsed defensively by `parsing`) or the hand-written `oracle` builds a task tree (`tree`) with a
success check at every node (LLM-written checks only through the `sandbox`); the executor (`executor`)
runs it with verify & retry on the skills (`skills`), which drive the env through the experts' 6-DoF
primitives."""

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
