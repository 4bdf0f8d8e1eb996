"""Fixtures of the exploration tests: a scripted OpenAI-compatible HTTP server on 127.0.0.1 (real sockets
for the real `openai` and `huggingface_hub` clients, with replies (status, body, delay) queued by the
test) and balance envs; the articulated test scene is in `scenes.py`."""

import contextlib
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from lerobot_juicer.envs.env import JuicerEnv


class ScriptedServer:
    def __init__(self):
        self.replies: list[tuple[int, dict | str, float]] = []
        self.requests: list[tuple[str, dict]] = []  # (path, JSON body) in arrival order
        self._lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 (the stdlib's name)
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])) or b"{}")
                with server._lock:
                    server.requests.append((self.path, body))
                    status, reply, delay = (
                        server.replies.pop(0) if server.replies else (500, "no reply queued", 0)
                    )
                time.sleep(delay)
                data = (json.dumps(reply) if isinstance(reply, dict) else reply).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                with contextlib.suppress(BrokenPipeError, ConnectionResetError):  # a client that timed out
                    self.wfile.write(data)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.api_base = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def queue(self, *replies):
        """Each reply: a chat text (str), or (status, body) / (status, body, delay)."""
        for reply in replies:
            self.replies.append((200, chat(reply), 0.0) if isinstance(reply, str) else (*reply, 0.0)[:3])

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


def chat(text: str) -> dict:
    return {
        "id": "x",
        "object": "chat.completion",
        "created": 0,
        "model": "scripted",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
    }


def completion(text: str) -> dict:
    choice = {"index": 0, "text": text, "logprobs": None, "finish_reason": "stop"}
    return {"id": "x", "object": "text_completion", "created": 0, "model": "scripted", "choices": [choice]}


def echoed(texts_tokens: list[list[tuple[str, float | None]]]) -> dict:
    """A completions reply echoing each prompt as the given (token, log-prob) list, plus one new token."""
    choices = []
    for i, tokens in enumerate(texts_tokens):
        tokens = [*tokens, ("!", -1.0)]
        offsets, at = [], 0
        for token, _ in tokens:
            offsets.append(at)
            at += len(token)
        logprobs = {
            "tokens": [t for t, _ in tokens],
            "token_logprobs": [p for _, p in tokens],
            "text_offset": offsets,
            "top_logprobs": None,
        }
        text = "".join(t for t, _ in tokens)
        choices.append({"index": i, "text": text, "logprobs": logprobs, "finish_reason": "length"})
    return {"id": "x", "object": "text_completion", "created": 0, "model": "scripted", "choices": choices}


@pytest.fixture
def server():
    scripted = ScriptedServer()
    yield scripted
    scripted.close()


@pytest.fixture(scope="module")
def balance_envs():
    return {robot: JuicerEnv(task="balance", robot=robot, obs_type="state") for robot in ("panda", "so100")}
