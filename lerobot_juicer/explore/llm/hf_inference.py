"""`--llm.backend=hf_inference`: Hugging Face Inference Providers (or any endpoint given as
`--llm.api_base`) through `huggingface_hub.InferenceClient`."""

from __future__ import annotations

from typing import Any

from lerobot_juicer.explore.errors import LLMError, LLMUnreachableError, TransientLLMError
from lerobot_juicer.explore.llm.base import LLMBackend, Sampling, register_backend
from lerobot_juicer.explore.llm.choice import CHOICE_MAX_TOKENS, choice_messages, choice_schema

_RETRY_STATUS = {408, 409, 429}  # and every 5xx
ROUTER = "Hugging Face's inference router"


@register_backend("hf_inference")
class HFInferenceBackend(LLMBackend):
    """Chat completions (`api=chat`) or TGI text generation (`api=completions`); `choose` asks for a
    constrained answer: a JSON-schema `response_format` (chat) or `grammar` (text generation)."""

    def __init__(self, config, cache=None):
        super().__init__(config, cache)
        self._client = None
        self._reached = False

    @property
    def client(self):
        if self._client is None:
            from huggingface_hub import InferenceClient

            target = (
                {"base_url": self.config.api_base}
                if self.config.api_base
                else {"model": self.config.model_id}
            )
            self._client = InferenceClient(
                **target,
                token=self.config.api_key,
                timeout=self.config.timeout_s,
                provider=self.config.provider,
            )
        return self._client

    def _call(self, method: str, *args, **kwargs) -> Any:
        import httpx
        from huggingface_hub.errors import HfHubHTTPError, InferenceTimeoutError, OfflineModeIsEnabled

        where = f"--llm.api_base={self.config.api_base}" if self.config.api_base else ROUTER
        if self.config.api_base:
            kwargs["model"] = self.config.model_id
        try:
            response = getattr(self.client, method)(*args, **kwargs)
        except (InferenceTimeoutError, httpx.TimeoutException) as error:
            raise TransientLLMError(f"time-out after {self.config.timeout_s} s: {error}") from None
        except OfflineModeIsEnabled:
            raise LLMUnreachableError(
                f"HF_HUB_OFFLINE=1 keeps huggingface_hub from reaching {where}; unset it to ask the model"
            ) from None
        except HfHubHTTPError as error:
            status = error.response.status_code if error.response is not None else 0
            if status in _RETRY_STATUS or status >= 500:
                raise TransientLLMError(f"HTTP {status}: {error}") from None
            raise LLMError(f"{where} refused the request (HTTP {status}): {error}") from None
        except httpx.TransportError as error:
            if not self._reached:
                raise LLMUnreachableError(
                    f"cannot reach {where} ({error}); check --llm.api_base and the network, or serve a "
                    "model locally (e.g. `transformers serve <model>`) and use --llm.backend=openai"
                ) from None
            raise TransientLLMError(f"connection lost: {error}") from None
        self._reached = True
        return response

    def _complete(self, prompt: str, max_tokens: int, stop: list[str] | None, sampling: Sampling) -> str:
        if self.config.api == "chat":
            return self._chat([{"role": "user", "content": prompt}], max_tokens, stop, sampling)
        return self._generate(prompt, max_tokens, stop, sampling)

    def _chat(self, messages, max_tokens, stop, sampling, **extra) -> str:
        response = self._call(
            "chat_completion",
            messages,
            max_tokens=max_tokens,
            stop=stop,
            temperature=sampling.temperature,
            seed=sampling.seed,
            **extra,
        )
        choices = getattr(response, "choices", None)
        return (choices[0].message.content if choices else None) or ""

    def _generate(self, prompt, max_tokens, stop, sampling, **extra) -> str:
        sample = sampling.temperature > 0
        text = self._call(
            "text_generation",
            prompt,
            max_new_tokens=max_tokens,
            stop=stop,
            do_sample=sample,
            temperature=sampling.temperature if sample else None,
            seed=sampling.seed,
            **extra,
        )
        return text if isinstance(text, str) else ""

    def _choose(self, prompt: str, options: list[str], sampling: Sampling) -> dict[str, Any]:
        schema = choice_schema(options)
        constrained = self.config.constraint != "none"
        if self.config.api == "chat":
            extra = {}
            if constrained:
                format_ = {"name": "choice", "schema": schema, "strict": True}
                extra["response_format"] = {"type": "json_schema", "json_schema": format_}
            reply = self._chat(choice_messages(prompt, options), CHOICE_MAX_TOKENS, None, sampling, **extra)
        else:
            extra = {"grammar": {"type": "json", "value": schema}} if constrained else {}
            reply = self._generate(prompt, CHOICE_MAX_TOKENS, ["\n"], sampling, **extra)
        return {"method": "constrained", "reply": reply}
