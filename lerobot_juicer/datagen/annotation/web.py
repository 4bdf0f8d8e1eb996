"""The local web page of `juicer-annotate`: scrub an episode's camera frames, mark bottlenecks, save.

Standard library only (`ThreadingHTTPServer`), so annotating needs nothing beyond the package itself.
The JSON API the page in `static/` talks to:

    GET  /api/episodes                  lengths and saved marks of every episode, camera names
    GET  /api/proposals                 automatic proposals (computed on first request: needs the sim)
    GET  /api/frame?episode=E&frame=F   the cameras of one frame side by side, JPEG (a state-only
                                        dataset's frames are rendered from `sim_state`)
    POST /api/save {"marks": {E: [F]}}  replaces the dataset's flags (`write_bottlenecks`)

Everything that touches the dataset goes through one `AnnotationSession`, whose lock serialises video
decoding and the save (which swaps the dataset folder under the decoder's feet).
"""

from __future__ import annotations

import io
import json
import logging
import secrets
import threading
from collections import OrderedDict
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np

from lerobot_juicer.datagen.annotation.flags import read_bottlenecks, write_bottlenecks
from lerobot_juicer.datagen.dataset.pictures import DatasetPictures, tile

logger = logging.getLogger(__name__)

STATIC = Path(__file__).with_name("static")
CONTENT_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css"}
FRAME_CACHE_SIZE = 1024  # encoded frames kept: a few episodes' worth of scrubbing without re-decoding
JPEG_QUALITY = 90


class RequestError(Exception):
    """A request the page should be told about (bad frame index, invalid marks): HTTP status + message."""

    def __init__(self, status: HTTPStatus, message: str):
        super().__init__(message)
        self.status = status


class AnnotationSession:
    """The dataset being annotated, its marks and its (lazily computed) proposals, shared by all requests.

    Args:
        dataset: a loaded LeRobotDataset; replaced by the reloaded one after every save.
        propose: dataset → {episode: proposed frames}; called once, on the first request for them,
            because it builds the simulation (seconds) and the page is useful before it is ready.
    """

    def __init__(self, dataset, propose: Callable[[object], dict[int, list[int]]] | None = None):
        self.dataset = dataset
        self.pictures = DatasetPictures(dataset)
        self.token = secrets.token_hex(4)  # in frame URLs, so the browser never shows another run's images
        self._propose = propose
        self._proposals: dict[int, list[int]] | None = None
        self._proposal_error: str | None = None
        self._lock = threading.Lock()  # the dataset: decoding and saving
        self._proposal_lock = threading.Lock()  # computed apart, so scrubbing goes on meanwhile
        self._frames: OrderedDict[tuple[int, int], bytes] = OrderedDict()

    def episodes(self) -> dict:
        with self._lock:
            meta = self.dataset.meta
            marks = read_bottlenecks(self.dataset)
            rows = meta.episodes.select_columns(["episode_index", "length"]).to_list()
            return {
                "repo_id": self.dataset.repo_id,
                "root": str(self.dataset.root),
                "fps": meta.fps,
                "cameras": self.pictures.cameras,
                "rendered": self.pictures.rendered,
                "token": self.token,
                "episodes": [
                    {
                        "index": r["episode_index"],
                        "length": r["length"],
                        "marks": marks.get(r["episode_index"], []),
                    }
                    for r in rows
                ],
            }

    def proposals(self) -> dict:
        """Episode → proposed frames, or the reason there are none (shown on the page's status line)."""
        with self._proposal_lock:
            if self._proposals is None and self._proposal_error is None:
                if self._propose is None:
                    self._proposal_error = "automatic proposals are off for this session"
                else:
                    try:
                        self._proposals = self._propose(self.dataset)
                    except Exception as e:  # the page works without proposals: report why, don't fail
                        logger.exception("computing bottleneck proposals failed")
                        self._proposal_error = f"no automatic proposals: {e}"
            if self._proposal_error is not None:
                return {"proposals": {}, "error": self._proposal_error}
            return {"proposals": {str(ep): frames for ep, frames in self._proposals.items()}, "error": None}

    def frame_jpeg(self, episode: int, frame: int) -> bytes:
        key = (episode, frame)
        with self._lock:
            if key in self._frames:
                self._frames.move_to_end(key)
                return self._frames[key]
            data = encode_jpeg(tile(self.pictures.images(self._global_index(episode, frame)), axis=1))
            self._frames[key] = data
            if len(self._frames) > FRAME_CACHE_SIZE:
                self._frames.popitem(last=False)
            return data

    def save(self, marks: dict[int, list[int]]) -> dict[int, list[int]]:
        with self._lock:
            try:
                self.dataset = write_bottlenecks(self.dataset, marks)
                self.pictures.dataset = self.dataset
            except ValueError as e:  # frames or episodes outside the dataset
                raise RequestError(HTTPStatus.BAD_REQUEST, str(e)) from e
            saved = read_bottlenecks(self.dataset)
        logger.info("saved %d bottleneck marks in %d episodes", sum(map(len, saved.values())), len(saved))
        return saved

    def close(self) -> None:
        """Frees the renderer of a state-only dataset's frames."""
        with self._lock:
            self.pictures.close()

    def _global_index(self, episode: int, frame: int) -> int:
        episodes = self.dataset.meta.episodes
        if not 0 <= episode < len(episodes):
            raise RequestError(
                HTTPStatus.NOT_FOUND, f"no episode {episode} (episodes 0..{len(episodes) - 1})"
            )
        row = episodes[episode]
        if not 0 <= frame < row["length"]:
            raise RequestError(
                HTTPStatus.NOT_FOUND, f"episode {episode} has frames 0..{row['length'] - 1}, not {frame}"
            )
        return int(row["dataset_from_index"]) + frame


def encode_jpeg(image: np.ndarray) -> bytes:
    """One JPEG of all cameras in a row, so a step is one request."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=JPEG_QUALITY)
    return buffer.getvalue()


def parse_marks(payload: object) -> dict[int, list[int]]:
    """The POSTed `{"marks": {"0": [3, 17]}}` → {0: [3, 17]}; anything else is a 400 with the reason."""
    marks = payload.get("marks") if isinstance(payload, dict) else None
    if not isinstance(marks, dict):
        raise RequestError(HTTPStatus.BAD_REQUEST, 'expected a JSON object {"marks": {episode: [frames]}}')
    try:
        return {int(ep): sorted({int(f) for f in frames}) for ep, frames in marks.items()}
    except (TypeError, ValueError) as e:
        raise RequestError(
            HTTPStatus.BAD_REQUEST, f"marks must map episode indices to frame lists: {e}"
        ) from e


class LocalPageHandler(BaseHTTPRequestHandler):
    """What every local page's handler shares: the Host check, JSON in and out, errors, static files."""

    # The page's files, served at / (index.html) and /static/<name>; a name in an earlier folder wins,
    # and every page gets the shared `page.css` of the annotation page's folder.
    static_dirs: tuple[Path, ...] = (STATIC,)

    server: LocalPageServer

    def _guarded(self, action: Callable[[], None]) -> None:
        try:
            self._check_host()
            action()
        except RequestError as e:
            self._send_error(e)
        except Exception as e:
            logger.exception("request %s failed", self.path)
            self._send_error(RequestError(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(e).__name__}: {e}"))

    def _check_host(self) -> None:
        """Refuse requests addressed to another name (DNS rebinding: a web page posing as localhost)."""
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]")
        if host not in self.server.allowed_hosts:
            raise RequestError(HTTPStatus.FORBIDDEN, f"unexpected Host header {host!r}")

    def _read_json(self) -> object:
        """The request's JSON body. Only `application/json` is read: that content type cannot be sent
        cross-origin without a CORS preflight, which this server never grants, so other web pages open
        in the browser cannot post to it."""
        if self.headers.get_content_type() != "application/json":
            raise RequestError(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, f"POST {self.path} takes application/json")
        length = int(self.headers.get("Content-Length") or 0)
        try:
            return json.loads(self.rfile.read(length) or b"null")
        except json.JSONDecodeError as e:
            raise RequestError(HTTPStatus.BAD_REQUEST, f"invalid JSON: {e}") from e

    def _send_static(self, path: str) -> None:
        name = "index.html" if path in ("", "/") else path.removeprefix("/static/")
        files = {  # names only: no path traversal
            p.name: p
            for folder in reversed(self.static_dirs)
            for p in folder.iterdir()
            if p.suffix in CONTENT_TYPES
        }
        if name not in files:
            raise RequestError(HTTPStatus.NOT_FOUND, f"not found: {path}")
        file = files[name]
        self._send(HTTPStatus.OK, f"{CONTENT_TYPES[file.suffix]}; charset=utf-8", file.read_bytes())

    def _send_json(self, payload: dict, status: HTTPStatus = HTTPStatus.OK) -> None:
        self._send(status, "application/json", json.dumps(payload).encode())

    def _send_error(self, error: RequestError) -> None:
        self._send_json({"error": str(error)}, error.status)

    def _send(
        self,
        status: HTTPStatus,
        content_type: str,
        body: bytes,
        cache: str = "no-store",
        headers: dict[str, str] | None = None,
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", cache)
        for name, value in (headers or {}).items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format, *args):  # noqa: A002 (the base class's signature)
        logger.debug("%s %s", self.address_string(), format % args)


class AnnotateHandler(LocalPageHandler):
    """Routes the page's requests to the server's `AnnotationSession`."""

    server: AnnotateServer

    def do_GET(self):  # noqa: N802 (http.server's naming)
        url = urlsplit(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        session = self.server.session
        routes = {
            "/api/episodes": lambda: self._send_json(session.episodes()),
            "/api/proposals": lambda: self._send_json(session.proposals()),
            "/api/frame": lambda: self._send_frame(query),
        }
        self._guarded(routes.get(url.path) or (lambda: self._send_static(url.path)))

    def do_POST(self):  # noqa: N802
        if urlsplit(self.path).path != "/api/save":
            self._send_error(RequestError(HTTPStatus.NOT_FOUND, f"no such endpoint: POST {self.path}"))
            return
        self._guarded(self._save)

    def _save(self) -> None:
        saved = self.server.session.save(parse_marks(self._read_json()))
        self._send_json({"marks": {str(ep): frames for ep, frames in saved.items()}})

    def _send_frame(self, query: dict[str, str]) -> None:
        try:
            episode, frame = int(query["episode"]), int(query["frame"])
        except (KeyError, ValueError) as e:
            raise RequestError(HTTPStatus.BAD_REQUEST, "expected /api/frame?episode=E&frame=F") from e
        data = self.server.session.frame_jpeg(episode, frame)
        # Frames never change within a session (the URL carries the session token): let the browser cache.
        self._send(HTTPStatus.OK, "image/jpeg", data, cache="private, max-age=3600")


class LocalPageServer(ThreadingHTTPServer):
    """A page's `ThreadingHTTPServer`: answers only requests addressed to `host` or to localhost."""

    daemon_threads = True

    def __init__(self, handler: type[LocalPageHandler], host: str, port: int):
        super().__init__((host, port), handler)
        self.allowed_hosts = {"127.0.0.1", "localhost", "::1", host}

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"


class AnnotateServer(LocalPageServer):
    """A `LocalPageServer` that carries the session its handlers serve."""

    def __init__(self, session: AnnotationSession, host: str, port: int):
        super().__init__(AnnotateHandler, host, port)
        self.session = session

    def server_close(self) -> None:
        super().server_close()
        self.session.close()  # its renderer thread, for datasets drawn from their sim_state
