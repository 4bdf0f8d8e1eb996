"""Errors of the explorer's LLM steps: replies that never came in format, servers that cannot be reached."""

from lerobot_juicer.errors import UserError


class LLMError(RuntimeError):
    """An LLM request failed for good (after retries, or for a reason retrying cannot fix)."""


class LLMReplyError(LLMError):
    """A reply was not in the expected format; `reason` says how."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class TransientLLMError(LLMError):
    """Worth retrying after a pause: rate limits (429), server errors (5xx), time-outs, dropped links."""


class LLMUnreachableError(UserError):
    """No server answers at the configured address."""
