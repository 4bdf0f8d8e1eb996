"""Every LLM request and its reply on disk, so a generation replays offline bit for bit.

A request is a JSON object (prompt, backend, model, the parameters that shape the reply). Its key is
the sha256 of its canonical JSON (sorted keys, no whitespace, UTF-8); the entry lives in
`<folder>/<key[:2]>/<key>.json` holding the request and the reply. Writes go to a temporary file in the
same folder and are renamed into place, so a reader never sees half an entry and concurrent writers of
the same key leave one complete file. JSON keeps strings exactly and floats by their shortest repr,
which reads back to the same float.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

from lerobot_juicer.explore.errors import LLMError


class CacheMissError(LLMError):
    """An offline cache has no entry for a request."""


def request_key(request: dict[str, Any]) -> str:
    """sha256 (hex) of the request's canonical JSON."""
    text = json.dumps(request, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class ResponseCache:
    """Replies by request, in `folder` (created on first write); `offline` makes a miss an error."""

    def __init__(self, folder: str | Path, *, offline: bool = False):
        self.folder = Path(folder)
        self.offline = offline
        self.hits = 0
        self.misses = 0
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"ResponseCache({str(self.folder)!r}, hits={self.hits}, misses={self.misses})"

    @property
    def hit_rate(self) -> float:
        """Hits over lookups; 0.0 before any lookup."""
        total = self.hits + self.misses
        return self.hits / total if total else 0.0

    def path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key}.json"

    def get(self, request: dict[str, Any]) -> Any | None:
        """The stored reply, or None on a miss (a `CacheMissError` when offline). Counts the lookup."""
        key = request_key(request)
        path = self.path(key)
        try:
            entry = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            entry = None
        except (OSError, ValueError) as error:
            raise LLMError(f"unreadable LLM cache entry {path}: {error}; delete it to ask again") from None
        if entry is not None and not (isinstance(entry, dict) and "reply" in entry):
            raise LLMError(f"unreadable LLM cache entry {path}: no reply in it; delete it to ask again")
        if entry is not None and entry.get("request") != request:
            raise LLMError(f"LLM cache entry {path} holds another request than its key says; delete it")
        with self._lock:
            if entry is None:
                self.misses += 1
            else:
                self.hits += 1
        if entry is None and self.offline:
            raise CacheMissError(
                f"no cached reply for this {request.get('call', 'LLM')} request in {self.folder} "
                f"(key {key[:12]}); run once with the LLM reachable, or leave offline mode"
            )
        return None if entry is None else entry["reply"]

    def put(self, request: dict[str, Any], reply: Any) -> Path:
        """Store `reply` for `request` atomically; returns the entry's path."""
        key = request_key(request)
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(
            {"key": key, "request": request, "reply": reply}, sort_keys=True, indent=1, ensure_ascii=False
        )
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{key[:12]}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(text + "\n")
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path
