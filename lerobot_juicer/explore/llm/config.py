"""`LLMConfig`: the `--llm.*` options, named like `lerobot-annotate --vlm.*` where the two overlap."""

from __future__ import annotations

from dataclasses import dataclass

APIS = ("chat", "completions")
CONSTRAINTS = ("json_schema", "guided_choice", "none")


@dataclass
class LLMConfig:
    """Which LLM answers the explorer's prompts, and how it is asked.

    Multiple-choice steps (`choose`) are scored by log-probabilities where the backend gives them
    (`transformers`; `openai` with `api=completions` on a server that echoes prompt log-probs) and
    otherwise asked for a constrained answer (`constraint`): `json_schema` sends OpenAI's
    `response_format` with an enum of the options, `guided_choice` sends vLLM's `guided_choice`, and
    `none` relies on the prompt alone. Either way a reply that is not exactly one option is malformed.
    """

    # openai | hf_inference | transformers | oracle (no LLM: the task's hand-written plan and check).
    backend: str = "oracle"
    # The model: a name the server knows (openai), a Hub id (hf_inference), or a Hub id or local folder
    # (transformers; a path to a .gguf file works too).
    model_id: str | None = None
    # openai: the server's base URL (default http://localhost:8000/v1); hf_inference: an endpoint URL
    # instead of Hugging Face's router.
    api_base: str | None = None
    # openai: default $OPENAI_API_KEY or "EMPTY" (local servers); hf_inference: default the stored token.
    api_key: str | None = None
    # "chat": the prompt is one user message; "completions": the model continues the prompt text.
    api: str = "chat"
    temperature: float = 0.0
    # The most tokens any call may generate; each call asks for its own number up to this.
    max_new_tokens: int = 1024
    timeout_s: float = 120.0
    # Retries per request for rate limits, server errors and time-outs, and, separately, for replies
    # that are not in format; the n-th retry of a malformed reply samples at `retry_temperature` with
    # seed `seed + n`, so it can differ from a temperature-0 first answer.
    max_retries: int = 5
    backoff_s: float = 1.0  # the first pause; it doubles with each retry, up to 60 s
    retry_temperature: float = 0.7
    seed: int = 0
    constraint: str = "json_schema"
    # hf_inference: the inference provider ("auto" lets Hugging Face pick).
    provider: str | None = None
    # transformers: the GGUF file inside `model_id` (a folder or Hub repo), dequantized on load.
    gguf_file: str | None = None
    device: str = "auto"  # transformers: "auto" (CUDA when present), "cpu", "cuda", "cuda:1", ...
    dtype: str = "auto"  # transformers: "auto" or a torch dtype name ("float32", "bfloat16")

    def __post_init__(self):
        from lerobot_juicer.explore.llm.backends import BACKENDS

        _choice("backend", self.backend, tuple(BACKENDS))
        _choice("api", self.api, APIS)
        _choice("constraint", self.constraint, CONSTRAINTS)
        if self.backend in ("openai", "hf_inference", "transformers") and not self.model_id:
            raise ValueError(f"--llm.model_id is required for --llm.backend={self.backend}")
        for name in ("max_new_tokens", "timeout_s", "backoff_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"--llm.{name} must be positive, got {getattr(self, name)}")
        if self.max_retries < 0:
            raise ValueError(f"--llm.max_retries must be >= 0, got {self.max_retries}")
        for name in ("temperature", "retry_temperature"):
            if not 0 <= getattr(self, name) <= 2:
                raise ValueError(f"--llm.{name} must be in [0, 2], got {getattr(self, name)}")

    def identity(self) -> dict:
        """What shapes a reply, hence part of every cache key (not the address, key or time limits)."""
        return {
            "backend": self.backend,
            "model_id": self.model_id,
            "gguf_file": self.gguf_file,
            "api": self.api,
            "temperature": self.temperature,
            "retry_temperature": self.retry_temperature,
            "seed": self.seed,
            "constraint": self.constraint,
            "provider": self.provider,
        }


def _choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"--llm.{name}={value!r} is not one of: {', '.join(choices)}")
