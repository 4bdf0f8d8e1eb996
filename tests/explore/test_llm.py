"""LLM backends, the reply cache and the choice protocol, against a scripted local HTTP server."""

import hashlib
import json
import socket
from dataclasses import dataclass, field

import draccus
import pytest

from lerobot_juicer.explore import (
    CacheMissError,
    LLMConfig,
    LLMError,
    LLMReplyError,
    LLMUnreachableError,
    ResponseCache,
    make_llm,
)
from lerobot_juicer.explore.cache import request_key
from lerobot_juicer.explore.llm import BACKENDS
from lerobot_juicer.explore.llm.choice import PRIMER, best_option, parse_choice, scored_continuation
from tests.explore.conftest import chat, completion, echoed

OPTIONS = ["yellow block", "closest box", "catapult arm"]


def _openai(server, tmp_path=None, **overrides):
    options = {"backend": "openai", "model_id": "scripted", "api_base": server.api_base, "backoff_s": 0.01}
    config = LLMConfig(**{**options, "max_retries": 3, **overrides})
    return make_llm(config, None if tmp_path is None else tmp_path / "cache")


# --- configuration ---------------------------------------------------------------------------------


def test_backends_are_registered_and_bad_choices_are_one_line_errors():
    assert set(BACKENDS) == {"openai", "hf_inference", "transformers", "oracle"}
    with pytest.raises(
        ValueError, match=r"--llm.backend='gpt4' is not one of: hf_inference, openai, oracle, transformers"
    ):
        LLMConfig(backend="gpt4")
    with pytest.raises(ValueError, match="--llm.model_id is required for --llm.backend=openai"):
        LLMConfig(backend="openai")
    with pytest.raises(ValueError, match="--llm.api='text' is not one of: chat, completions"):
        LLMConfig(backend="openai", model_id="m", api="text")
    with pytest.raises(ValueError, match="--llm.constraint='regex' is not one of"):
        LLMConfig(constraint="regex")


def test_the_config_parses_from_the_command_line_as_llm_options():
    @dataclass
    class Explore:
        llm: LLMConfig = field(default_factory=LLMConfig)

    cfg = draccus.parse(
        Explore,
        args=[
            "--llm.backend=transformers",
            "--llm.model_id=org/model",
            "--llm.gguf_file=m.gguf",
            "--llm.max_retries=2",
        ],
    )
    assert (cfg.llm.backend, cfg.llm.model_id, cfg.llm.gguf_file, cfg.llm.max_retries) == (
        "transformers",
        "org/model",
        "m.gguf",
        2,
    )
    assert cfg.llm.temperature == 0.0 and cfg.llm.api == "chat"


def test_the_oracle_refuses_every_prompt_even_a_cached_one(tmp_path):
    llm = make_llm(LLMConfig(), tmp_path)
    request = {"call": "complete", "prompt": "p", "max_tokens": 4, "stop": None, "attempt": 0}
    llm.cache.put({**request, **llm.config.identity()}, "cached")
    for call in (lambda: llm.complete("p", max_tokens=4), lambda: llm.choose("p", OPTIONS)):
        with pytest.raises(LLMError, match="reached --llm.backend=oracle, which has no LLM"):
            call()
    assert llm.cache.hits == 0


# --- the cache -------------------------------------------------------------------------------------


def test_cache_keys_are_sha256_of_canonical_json_and_entries_round_trip_exactly(tmp_path):
    cache = ResponseCache(tmp_path)
    request = {"prompt": "déjà vu\n#", "model_id": "m", "temperature": 0.0, "options": ["a", "b"]}
    canonical = json.dumps(request, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    assert request_key(request) == hashlib.sha256(canonical.encode()).hexdigest()
    assert request_key(dict(reversed(request.items()))) == request_key(request)
    reply = {"method": "logprobs", "scores": [-0.1 + -0.2, -1e-300, 1 / 3, float("-inf")], "text": "ü\n"}
    path = cache.put(request, reply)
    assert path == tmp_path / request_key(request)[:2] / f"{request_key(request)}.json"
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # the temporary file was renamed
    assert cache.get(request) == reply and cache.get(request)["scores"][0] == -0.1 + -0.2
    assert cache.get({**request, "temperature": 0.7}) is None
    assert (cache.hits, cache.misses, cache.hit_rate) == (2, 1, 2 / 3)


def test_cache_offline_misses_corrupt_entries_and_mismatched_requests_are_errors(tmp_path):
    offline = ResponseCache(tmp_path, offline=True)
    with pytest.raises(CacheMissError, match="no cached reply for this complete request"):
        offline.get({"call": "complete", "prompt": "x"})
    cache = ResponseCache(tmp_path)
    path = cache.put({"prompt": "a"}, "A")
    path.write_text("{not json")
    with pytest.raises(LLMError, match="unreadable LLM cache entry"):
        cache.get({"prompt": "a"})
    entry = {"key": path.stem, "request": {"prompt": "b"}, "reply": "B"}
    path.write_text(json.dumps(entry))
    with pytest.raises(LLMError, match="holds another request than its key says"):
        cache.get({"prompt": "a"})


# --- the choice protocol ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("reply", "answer"),
    [
        ("closest box", "closest box"),
        ("  closest box\n", "closest box"),
        ('"closest box"', "closest box"),
        ('{"answer": "catapult arm"}', "catapult arm"),
        ('```json\n{"answer": "yellow block"}\n```', "yellow block"),
    ],
)
def test_a_constrained_reply_must_be_exactly_one_option(reply, answer):
    assert parse_choice(reply, OPTIONS) == answer


@pytest.mark.parametrize(
    "reply",
    [
        "",
        "Closest box",
        "closest box.",
        "the closest box",
        "closest",
        "yellow block, closest box",
        '{"answer": "table"}',
        '{"answer": "closest box", "why": "near"}',
        '["closest box"]',
        "I would pick the yellow block",
    ],
)
def test_anything_else_is_malformed(reply):
    with pytest.raises(LLMReplyError, match="is not exactly one of: yellow block, closest box, catapult arm"):
        parse_choice(reply, OPTIONS)


def test_scoring_helpers():
    assert scored_continuation("pick:", "cup") == " cup\n" and scored_continuation("pick: ", "cup") == "cup\n"
    assert best_option([-3.0, -1.0, -1.0], OPTIONS) == "closest box"  # ties go to the first listed
    with pytest.raises(LLMReplyError, match="do not score the 3 options"):
        best_option([-1.0, float("nan"), -2.0], OPTIONS)
    with pytest.raises(ValueError, match="options must be distinct"):
        make_llm(LLMConfig(backend="openai", model_id="m")).choose("q", ["a", "a"])


# --- the openai backend on a scripted server -------------------------------------------------------


def test_rate_limits_server_errors_and_time_outs_are_retried_with_backoff(server):
    llm = _openai(server, timeout_s=0.3)
    server.queue((429, {"error": {"message": "slow down"}}), (503, {"error": {"message": "busy"}}))
    server.queue((200, chat("late"), 1.0), "red")
    assert llm.complete("Name a colour.", max_tokens=5, stop=["\n"]) == "red"
    assert (llm.stats.requests, llm.stats.transient_retries) == (4, 3)
    path, body = server.requests[-1]
    assert path == "/v1/chat/completions"
    assert body["messages"] == [{"role": "user", "content": "Name a colour."}]
    assert (body["max_tokens"], body["stop"], body["temperature"], body["seed"]) == (5, ["\n"], 0.0, 0)


def test_retries_give_up_with_the_last_reason_and_client_errors_are_not_retried(server):
    llm = _openai(server, max_retries=1)
    server.queue((500, {"error": {"message": "boom"}}), (502, {"error": {"message": "bad gateway"}}))
    with pytest.raises(LLMError, match="openai: gave up after 2 tries: HTTP 502"):
        llm.complete("x", max_tokens=3)
    server.queue((400, {"error": {"message": "max_tokens too large"}}))
    with pytest.raises(LLMError, match=r"refused the request \(HTTP 400\): max_tokens too large$") as error:
        llm.complete("x", max_tokens=3)
    assert f"--llm.api_base={server.api_base}" in str(error.value) and len(server.requests) == 3


def test_an_unreachable_server_is_one_line_naming_the_option_and_how_to_start_one():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]  # closed again: nothing listens there
    llm = make_llm(LLMConfig(backend="openai", model_id="m", api_base=f"http://127.0.0.1:{port}/v1"))
    with pytest.raises(LLMUnreachableError) as error:
        llm.complete("x", max_tokens=3)
    message = str(error.value)
    assert "\n" not in message and f"--llm.api_base=http://127.0.0.1:{port}/v1" in message
    assert "transformers serve" in message and llm.stats.transient_retries == 0


def test_choose_asks_a_constrained_answer_and_retries_malformed_replies_hotter(server):
    llm = _openai(server)
    server.queue("I think the yellow block", '{"answer": "closest box"}')
    assert llm.choose("Where does the block go?", OPTIONS) == "closest box"
    assert llm.stats.malformed == 1
    (_, first), (_, second) = server.requests
    assert first["response_format"]["json_schema"]["schema"]["properties"]["answer"]["enum"] == OPTIONS
    assert len(first["messages"]) == 2 * len(PRIMER) + 1
    assert first["messages"][-1]["content"].startswith(
        "Where does the block go?\n\nReply with exactly one of:"
    )
    assert (first["temperature"], first["seed"], second["temperature"], second["seed"]) == (0.0, 0, 0.7, 1)


def test_a_model_that_never_answers_in_format_raises_with_the_reason(server):
    llm = _openai(server, max_retries=2, constraint="guided_choice")
    server.queue("hmm", "maybe the box", "the arm")
    with pytest.raises(
        LLMReplyError, match=r"3 replies named none of the options; last: reply 'the arm' is not"
    ):
        llm.choose("Which?", OPTIONS)
    assert llm.stats.malformed == 3 and server.requests[0][1]["guided_choice"] == OPTIONS
    assert "response_format" not in server.requests[0][1]


def test_ask_retries_replies_its_parser_rejects(server):
    llm = _openai(server)

    def parse(text):
        if not text.isdigit():
            raise LLMReplyError(f"{text!r} is not a number")
        return int(text)

    server.queue("seven", "7")
    assert llm.ask("How many?", parse, max_tokens=4) == 7 and llm.stats.malformed == 1


def test_completions_servers_score_options_by_echoed_log_probs(server):
    llm = _openai(server, api="completions")
    prompt = "task: put the block in the box\npick:"
    tokens = [
        [(prompt, -5.0), (" " + o.split()[0], lp), (" " + o.split()[1] + "\n", -0.5)]
        for o, lp in zip(OPTIONS, (-0.2, -2.0, -1.0), strict=True)
    ]
    server.queue((200, echoed(tokens)))
    assert llm.choose(prompt, OPTIONS) == "yellow block"
    path, body = server.requests[0]
    assert path == "/v1/completions" and body["echo"] is True and body["logprobs"] == 1
    assert body["prompt"] == [prompt + scored_continuation(prompt, o) for o in OPTIONS]
    server.queue((404, {"error": {"message": "echo not supported"}}), (200, completion(" catapult arm")))
    assert llm.choose(prompt + " ", OPTIONS) == "catapult arm"  # falls back to a constrained answer
    assert server.requests[-1][0] == "/v1/completions" and server.requests[-1][1]["stop"] == ["\n"]
    server.queue((200, completion("closest box")))
    assert llm.choose(prompt + "  ", OPTIONS) == "closest box" and len(server.requests) == 4  # no echo again


def test_the_cache_replays_a_run_offline_bit_for_bit(server, tmp_path):
    llm = _openai(server, tmp_path)
    server.queue((503, {"error": {"message": "busy"}}), "red", "not an option", "catapult arm")
    first = [llm.complete("Name a colour.", max_tokens=5), llm.choose("Which?", OPTIONS)]
    assert first == ["red", "catapult arm"] and (llm.cache.hits, llm.cache.misses) == (0, 3)
    server.close()
    replay = make_llm(llm.config, tmp_path / "cache", offline=True)
    assert [replay.complete("Name a colour.", max_tokens=5), replay.choose("Which?", OPTIONS)] == first
    assert (replay.cache.hits, replay.cache.misses, replay.stats.requests, replay.stats.malformed) == (
        3,
        0,
        0,
        1,
    )
    with pytest.raises(CacheMissError):
        replay.complete("Name a shape.", max_tokens=5)


# --- hf_inference through an endpoint URL ----------------------------------------------------------


def test_hf_inference_talks_to_an_endpoint_and_retries_its_server_errors(server, monkeypatch):
    monkeypatch.setattr("huggingface_hub.constants.HF_HUB_OFFLINE", False)  # the tests run offline
    config = LLMConfig(backend="hf_inference", model_id="scripted", api_base=server.api_base, backoff_s=0.01)
    llm = make_llm(config)
    server.queue((503, {"error": "loading"}), "blue", '{"answer": "catapult arm"}')
    assert llm.complete("Name a colour.", max_tokens=5) == "blue"
    assert llm.choose("Which?", OPTIONS) == "catapult arm"
    assert llm.stats.transient_retries == 1
    (path, body) = server.requests[-1]
    assert path.endswith("/chat/completions") and body["model"] == "scripted"
    assert '"enum": ' + json.dumps(OPTIONS) in json.dumps(body["response_format"])  # the hub's own shape
