"""The transformers backend on a tiny random Llama built here: scoring, generation, caching, errors."""

import pytest
import torch

from lerobot_juicer.errors import UserError
from lerobot_juicer.explore import LLMConfig, make_llm
from lerobot_juicer.explore.llm.choice import scored_continuation

WORDS = [
    "<unk>",
    "<eos>",
    "user",
    "assistant",
    ":",
    "pick",
    "the",
    "yellow",
    "block",
    "closest",
    "box",
    "arm",
    "go",
]
OPTIONS = ["yellow block", "closest box", "arm"]
TEMPLATE = (
    "{% for m in messages %}{{ m['role'] }} : {{ m['content'] }} {% endfor %}"
    "{% if add_generation_prompt %}assistant :{% endif %}"
)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    """A 2-layer Llama with random weights (seed 0) and a word-level tokenizer, saved to a folder."""
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import LlamaConfig, LlamaForCausalLM, PreTrainedTokenizerFast

    folder = tmp_path_factory.mktemp("tiny_llama")
    backend = Tokenizer(models.WordLevel({w: i for i, w in enumerate(WORDS)}, unk_token="<unk>"))
    backend.pre_tokenizer = pre_tokenizers.WhitespaceSplit()
    tokenizer = PreTrainedTokenizerFast(tokenizer_object=backend, unk_token="<unk>", eos_token="<eos>")
    tokenizer.chat_template = TEMPLATE
    tokenizer.save_pretrained(folder)
    torch.manual_seed(0)
    config = LlamaConfig(
        vocab_size=len(WORDS),
        hidden_size=16,
        intermediate_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        num_key_value_heads=2,
        max_position_embeddings=64,
        eos_token_id=1,
        bos_token_id=None,
        pad_token_id=None,
    )
    LlamaForCausalLM(config).save_pretrained(folder)
    return folder


def _llm(folder, cache=None, **overrides):
    return make_llm(LLMConfig(backend="transformers", model_id=str(folder), device="cpu", **overrides), cache)


def _score_alone(model, context: list[int], continuation: list[int]) -> float:
    """The summed log-prob of `continuation` after `context`, one unpadded sequence at a time."""
    ids = torch.tensor([context + continuation])
    with torch.no_grad():
        logprobs = torch.log_softmax(model(input_ids=ids).logits[0].float(), dim=-1)
    return sum(float(logprobs[len(context) - 1 + i, token]) for i, token in enumerate(continuation))


@pytest.mark.parametrize("api", ["completions", "chat"])
def test_choose_scores_each_options_continuation_as_the_model_does_unbatched(tiny_model, api):
    llm = _llm(tiny_model, api=api)
    prompt = "pick the block :"
    model, tokenizer = llm.load()
    scores = llm.scores(prompt, OPTIONS)
    if api == "completions":
        context = tokenizer(prompt)["input_ids"]
        continuations = [
            tokenizer(scored_continuation(prompt, o), add_special_tokens=False)["input_ids"] for o in OPTIONS
        ]
    else:
        text = tokenizer.apply_chat_template(
            [{"role": "user", "content": prompt}], add_generation_prompt=True, tokenize=False
        )
        assert text == "user : pick the block : assistant :"
        context = tokenizer(text, add_special_tokens=False)["input_ids"]
        continuations = [tokenizer(o, add_special_tokens=False)["input_ids"] + [1] for o in OPTIONS]
    expected = [_score_alone(model, context, c) for c in continuations]
    assert scores == pytest.approx(expected, abs=1e-5)
    assert llm.choose(prompt, OPTIONS) == OPTIONS[max(range(3), key=lambda i: expected[i])]


def test_generation_is_greedy_stops_before_the_stop_string_and_replays_from_the_cache(tiny_model, tmp_path):
    llm = _llm(tiny_model, tmp_path, api="completions")
    full = llm.complete("pick the", max_tokens=6)
    assert full == llm.complete("pick the", max_tokens=6) and llm.cache.hits == 1
    words = full.split()
    assert len(words) >= 2 and set(words) <= set(WORDS[2:])
    stopped = llm.complete("pick the", max_tokens=6, stop=[words[1]])
    assert stopped == full[: full.index(words[1])]
    replay = _llm(tiny_model, make_llm(llm.config, tmp_path, offline=True).cache, api="completions")
    assert replay.complete("pick the", max_tokens=6) == full and not replay.loaded  # no model was loaded


def test_gguf_paths_and_load_failures():
    llm = _llm("/models/smol/model.Q4.gguf")
    assert llm.source() == ("/models/smol", "model.Q4.gguf")
    with pytest.raises(
        UserError,
        match=r"cannot load --llm.model_id=/models/smol/model.Q4.gguf --llm.gguf_file=model.Q4.gguf: ",
    ):
        llm.complete("x", max_tokens=2)
