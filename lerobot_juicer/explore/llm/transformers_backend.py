"""`--llm.backend=transformers`: a causal LM in this process, by Hub id, local folder or GGUF file
(dequantized by transformers with the `gguf` package); loaded on the first request that needs it."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from lerobot_juicer.errors import UserError
from lerobot_juicer.explore.llm.base import LLMBackend, Sampling, register_backend
from lerobot_juicer.explore.llm.choice import scored_continuation


@functools.cache
def _stop_on_text() -> type:
    """The stopping criterion class, made on first use so that importing this module stays light."""
    from transformers import StoppingCriteria

    class StopOnText(StoppingCriteria):
        """Stops once the decoded new text contains a stop string (any tokenizer; transformers' own
        `stop_strings` needs byte-level vocabularies)."""

        def __init__(self, tokenizer, start: int, stops: list[str]):
            self.tokenizer, self.start, self.stops = tokenizer, start, stops

        def __call__(self, input_ids, scores, **kwargs):
            import torch

            texts = self.tokenizer.batch_decode(input_ids[:, self.start :], skip_special_tokens=True)
            return torch.tensor([any(s in t for s in self.stops) for t in texts], device=input_ids.device)

    return StopOnText


@register_backend("transformers")
class TransformersBackend(LLMBackend):
    """Greedy (or, on retries, seeded sampled) generation; `choose` sums each option's token log-probs."""

    def __init__(self, config, cache=None):
        super().__init__(config, cache)
        self._model = None
        self._tokenizer = None

    @property
    def loaded(self) -> bool:
        return self._model is not None

    def source(self) -> tuple[str, str | None]:
        """(folder or Hub id, GGUF file name or None); a `model_id` ending in .gguf names the file."""
        model_id, gguf = self.config.model_id, self.config.gguf_file
        if gguf is None and model_id.endswith(".gguf"):
            path = Path(model_id)
            return str(path.parent), path.name
        return model_id, gguf

    def load(self):
        """(model, tokenizer), loading them once; a UserError names the model when that fails."""
        if self._model is None:
            import torch
            from transformers import AutoModelForCausalLM, AutoTokenizer

            source, gguf = self.source()
            kwargs = {"gguf_file": gguf} if gguf else {}
            device = self.config.device
            if device == "auto":
                device = "cuda" if torch.cuda.is_available() else "cpu"
            try:
                tokenizer = AutoTokenizer.from_pretrained(source, **kwargs)
                model = AutoModelForCausalLM.from_pretrained(source, dtype=self.config.dtype, **kwargs)
            except (OSError, ValueError) as error:
                first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
                raise UserError(
                    f"cannot load --llm.model_id={self.config.model_id}"
                    + (f" --llm.gguf_file={gguf}" if gguf else "")
                    + f": {first}"
                ) from None
            self._model, self._tokenizer = model.to(device).eval(), tokenizer
        return self._model, self._tokenizer

    def _eos_ids(self) -> list[int]:
        model, tokenizer = self.load()
        eos = model.generation_config.eos_token_id
        eos = tokenizer.eos_token_id if eos is None else eos
        return [] if eos is None else [eos] if isinstance(eos, int) else list(eos)

    def _context_ids(self, prompt: str) -> list[int]:
        """The prompt's tokens: as a chat turn awaiting the reply (api=chat) or as plain text."""
        _, tokenizer = self.load()
        if self.config.api == "chat":
            if not tokenizer.chat_template:
                raise UserError(f"{self.config.model_id} has no chat template; use --llm.api=completions")
            messages = [{"role": "user", "content": prompt}]
            text = tokenizer.apply_chat_template(messages, add_generation_prompt=True, tokenize=False)
            return tokenizer(text, add_special_tokens=False)["input_ids"]
        return tokenizer(prompt)["input_ids"]

    def _complete(self, prompt: str, max_tokens: int, stop: list[str] | None, sampling: Sampling) -> str:
        import torch
        from transformers import StoppingCriteriaList

        model, tokenizer = self.load()
        ids = torch.tensor([self._context_ids(prompt)], device=model.device)
        sample = sampling.temperature > 0
        options: dict[str, Any] = {"max_new_tokens": max_tokens, "do_sample": sample}
        if sample:
            options["temperature"] = sampling.temperature
        if stop:
            options["stopping_criteria"] = StoppingCriteriaList(
                [_stop_on_text()(tokenizer, ids.shape[1], stop)]
            )
        eos = self._eos_ids()
        with torch.random.fork_rng(devices=[model.device] if model.device.type == "cuda" else []):
            torch.manual_seed(sampling.seed)
            with torch.no_grad():
                out = model.generate(
                    ids,
                    attention_mask=torch.ones_like(ids),
                    pad_token_id=eos[0] if eos else None,
                    **options,
                )
        text = tokenizer.decode(out[0, ids.shape[1] :], skip_special_tokens=True)
        cut = min((i for i in (text.find(s) for s in stop or ()) if i >= 0), default=len(text))
        return text[:cut]

    def _choose(self, prompt: str, options: list[str], sampling: Sampling) -> dict[str, Any]:
        return {"method": "logprobs", "scores": self.scores(prompt, options)}

    def scores(self, prompt: str, options: list[str]) -> list[float]:
        """Summed log-probability of each option's continuation (see `choice.scored_continuation`)."""
        import torch

        model, tokenizer = self.load()
        context = self._context_ids(prompt)
        if not context:
            raise ValueError("choose needs a non-empty prompt to score the options after")
        if self.config.api == "chat":
            continuations = [
                tokenizer(o, add_special_tokens=False)["input_ids"] + self._eos_ids()[:1] for o in options
            ]
        else:
            continuations = [
                tokenizer(scored_continuation(prompt, o), add_special_tokens=False)["input_ids"]
                for o in options
            ]
        width = len(context) + max(map(len, continuations))
        batch = torch.zeros((len(options), width), dtype=torch.long)
        mask = torch.zeros_like(batch)
        for row, continuation in enumerate(continuations):
            ids = context + continuation
            batch[row, : len(ids)] = torch.tensor(ids)
            mask[row, : len(ids)] = 1
        with torch.no_grad():
            logits = model(input_ids=batch.to(model.device), attention_mask=mask.to(model.device)).logits
        logprobs = torch.log_softmax(logits.float(), dim=-1).cpu()
        scores = []
        for row, continuation in enumerate(continuations):
            positions = torch.arange(len(context) - 1, len(context) + len(continuation) - 1)
            scores.append(float(logprobs[row, positions, torch.tensor(continuation)].sum()))
        return scores
