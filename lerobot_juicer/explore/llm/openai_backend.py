"""`--llm.backend=openai`: any OpenAI-compatible server (vLLM, TGI, llama.cpp, Ollama, `transformers
serve`, OpenAI itself) through the `openai` package, on its chat or completions endpoint."""

from __future__ import annotations

import os
import socket
from typing import Any
from urllib.parse import urlsplit

from lerobot_juicer.explore.errors import LLMError, LLMUnreachableError, TransientLLMError
from lerobot_juicer.explore.llm.base import LLMBackend, Sampling, register_backend
from lerobot_juicer.explore.llm.choice import (
    CHOICE_MAX_TOKENS,
    choice_messages,
    choice_schema,
    scored_continuation,
)

DEFAULT_API_BASE = "http://localhost:8000/v1"
_RETRY_STATUS = {408, 409, 429}  # and every 5xx


def unreachable_message(api_base: str, error: object) -> str:
    return (
        f"no LLM server answers at --llm.api_base={api_base} ({error}); start one, e.g. "
        f"`transformers serve <model> --port 8000` or `vllm serve <model>`, or point --llm.api_base at it"
    )


def check_reachable(api_base: str, timeout_s: float) -> None:
    """Raise `LLMUnreachableError` unless something accepts a connection at `api_base`'s host and port
    (before a generation starts its workers, where the first request would fail it less plainly)."""
    url = urlsplit(api_base)
    if url.scheme not in ("http", "https") or not url.hostname:
        raise LLMUnreachableError(f"--llm.api_base={api_base} is not an http(s) URL, e.g. {DEFAULT_API_BASE}")
    port = url.port or (443 if url.scheme == "https" else 80)
    try:
        socket.create_connection((url.hostname, port), timeout=min(timeout_s, 10.0)).close()
    except OSError as error:
        raise LLMUnreachableError(
            unreachable_message(api_base, error) + "; or replay cached replies with --offline=true"
        ) from None


def server_message(error) -> str:
    """The server's own message of an `openai.APIStatusError`, without the client's prefix."""
    body = error.body
    message = body.get("message") if isinstance(body, dict) else None
    return str(message) if message else error.message


@register_backend("openai")
class OpenAIBackend(LLMBackend):
    """Chat (`api=chat`) or text completions (`api=completions`); `choose` scores options by echoed
    prompt log-probs on a completions server that returns them, else asks for a constrained answer."""

    def __init__(self, config, cache=None):
        super().__init__(config, cache)
        self.api_base = config.api_base or DEFAULT_API_BASE
        self._client = None
        self._reached = False  # a request got an answer: later connection errors are transient
        self._echo = config.api == "completions"  # False once the server refuses echoed log-probs

    @property
    def client(self):
        if self._client is None:
            import openai

            key = self.config.api_key or os.environ.get("OPENAI_API_KEY") or "EMPTY"
            self._client = openai.OpenAI(
                base_url=self.api_base, api_key=key, timeout=self.config.timeout_s, max_retries=0
            )
        return self._client

    def _call(self, create, **kwargs) -> Any:
        """One request; OpenAI's errors mapped to retry (429, 5xx, time-outs) or stop."""
        import openai

        try:
            response = create(model=self.config.model_id, **kwargs)
        except openai.APITimeoutError as error:
            raise TransientLLMError(f"time-out after {self.config.timeout_s} s: {error}") from None
        except openai.APIConnectionError as error:
            if not self._reached:
                raise LLMUnreachableError(unreachable_message(self.api_base, error)) from None
            raise TransientLLMError(f"connection lost: {error}") from None
        except openai.APIStatusError as error:
            if error.status_code in _RETRY_STATUS or error.status_code >= 500:
                raise TransientLLMError(f"HTTP {error.status_code}: {server_message(error)}") from None
            raise
        self._reached = True
        return response

    def _complete(self, prompt: str, max_tokens: int, stop: list[str] | None, sampling: Sampling) -> str:
        params = {"max_tokens": max_tokens, "stop": stop, "temperature": sampling.temperature}
        return self._text(prompt, params, sampling)

    def _text(self, prompt: str | list[dict], params: dict, sampling: Sampling) -> str:
        import openai

        try:
            if self.config.api == "chat":
                messages = [{"role": "user", "content": prompt}] if isinstance(prompt, str) else prompt
                response = self._call(
                    self.client.chat.completions.create, messages=messages, seed=sampling.seed, **params
                )
                message = response.choices[0].message if response.choices else None
                return (message.content if message is not None else None) or ""
            response = self._call(self.client.completions.create, prompt=prompt, seed=sampling.seed, **params)
            return (response.choices[0].text if response.choices else None) or ""
        except openai.APIStatusError as error:
            raise LLMError(
                f"the server at --llm.api_base={self.api_base} refused the request "
                f"(HTTP {error.status_code}): {server_message(error)}"
            ) from None

    def _choose(self, prompt: str, options: list[str], sampling: Sampling) -> dict[str, Any]:
        if self._echo:
            scores = self._echo_scores(prompt, options)
            if scores is not None:
                return {"method": "logprobs", "scores": scores}
        params: dict[str, Any] = {"max_tokens": CHOICE_MAX_TOKENS, "temperature": sampling.temperature}
        extra = self.config.constraint
        if extra == "guided_choice":
            params["extra_body"] = {"guided_choice": options}
        if self.config.api == "chat":
            if extra == "json_schema":
                schema = {"name": "choice", "schema": choice_schema(options), "strict": True}
                params["response_format"] = {"type": "json_schema", "json_schema": schema}
            reply = self._text(choice_messages(prompt, options), params, sampling)
        else:
            reply = self._text(prompt, {**params, "stop": ["\n"]}, sampling)
        return {"method": "constrained", "reply": reply}

    def _echo_scores(self, prompt: str, options: list[str]) -> list[float] | None:
        """Summed log-probs of each option's continuation, from one echoed completions request; None
        (and no further tries) when the server does not echo prompt log-probs."""
        import openai

        texts = [prompt + scored_continuation(prompt, option) for option in options]
        try:
            response = self._call(
                self.client.completions.create,
                prompt=texts,
                max_tokens=1,
                echo=True,
                logprobs=1,
                temperature=0,
            )
        except openai.APIStatusError:
            self._echo = False
            return None
        choices = sorted(response.choices, key=lambda c: c.index)
        scores = []
        for text, choice in zip(texts, choices, strict=False):
            logprobs = choice.logprobs
            offsets = getattr(logprobs, "text_offset", None)
            values = getattr(logprobs, "token_logprobs", None)
            if len(choices) != len(texts) or not offsets or not values or len(offsets) != len(values):
                self._echo = False
                return None
            ends = [*offsets[1:], len(choice.text)]
            picked = [
                v
                for start, end, v in zip(offsets, ends, values, strict=True)
                if end > len(prompt) and start < len(text)
            ]
            if not picked or any(v is None for v in picked):
                self._echo = False
                return None
            scores.append(float(sum(picked)))
        return scores
