"""What the operator sees while teleoperating: a local web page of the cameras, or MuJoCo's own viewer.

The web view serves the front and wrist cameras on 127.0.0.1 with the annotation page's server pieces
(`annotation.web`). The control loop only hands over the newest images (`FrameBoard.publish`); JPEG
encoding happens in the server's threads, once per frame and only while a page is watching, so a slow
browser never slows the simulation. Its JSON/JPEG API:

    GET  /api/info            fps, cameras, key help, whether the page's keys drive the arm
    GET  /api/frame?after=N   the first frame newer than N as one JPEG (cameras side by side), waiting
                              up to a second for it (204 if none came, 410 once teleop has ended);
                              headers X-Frame-Seq, X-Episode, X-Sim-Time
    POST /api/keys {"held": […]}  keys held on the page, for `--teleop.type=browser`
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from http import HTTPStatus
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np

from lerobot_juicer.datagen.annotation.web import (
    STATIC,
    LocalPageHandler,
    LocalPageServer,
    RequestError,
    encode_jpeg,
)
from lerobot_juicer.datagen.dataset.pictures import tile
from lerobot_juicer.datagen.teleop.commands import KeyDevice, describe_keymap
from lerobot_juicer.datagen.teleop.devices import BrowserKeys, TeleopUnavailableError

logger = logging.getLogger(__name__)

CAMERAS = ("front", "wrist")
POLL_TIMEOUT = 1.0  # s a frame request waits for a newer frame: bounds how long shutdown waits on it
FAREWELL_WAIT = 1.0  # s closing waits for a watching page to ask again and be told teleop has ended
WATCHED_FOR = 3.0  # s after its last request a page still counts as watching
# Without images in the observation the page's pictures are rendered in the control loop: at most
# RENDER_FPS of them, and on a slow machine few enough that rendering takes at most RENDER_SHARE of the time.
RENDER_FPS = 15.0
RENDER_SHARE = 0.2


class View:
    """Shows the simulation to the operator; `show` is called after every reset, step and undo."""

    def show(self, env, observation: dict | None, episode: int | None = None) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Release windows and sockets; safe to call twice."""


class FrameBoard:
    """The newest frame, handed from the control loop to the server's threads.

    `publish` stores references (the env returns fresh arrays every step) and wakes waiting requests;
    the JPEG is encoded by the first request that wants it and kept until the next frame.
    """

    def __init__(self):
        self._changed = threading.Condition()
        self._seq, self._images, self._jpeg, self._caption = 0, None, None, {}
        self._last_request = float("-inf")
        self.closed = False
        self.farewell = threading.Event()  # set once a page has been told (410) that teleop has ended

    def watched(self) -> bool:
        return time.monotonic() - self._last_request < WATCHED_FOR

    def publish(self, images: list[np.ndarray], caption: dict[str, str]) -> None:
        with self._changed:
            self._seq += 1
            self._images, self._jpeg, self._caption = images, None, caption
            self._changed.notify_all()

    def newer_than(self, seq: int, timeout: float = POLL_TIMEOUT) -> tuple[int, bytes, dict] | None:
        """(seq, JPEG, caption) of the first frame after `seq`, or None if none came within `timeout`."""
        with self._changed:
            self._last_request = time.monotonic()
            self._changed.wait_for(lambda: self._seq > seq or self.closed, timeout)
            if self.closed:
                self.farewell.set()
                raise RequestError(HTTPStatus.GONE, "teleoperation has ended")
            if self._seq <= seq or self._images is None:
                return None
            if self._jpeg is None:
                self._jpeg = encode_jpeg(tile(self._images, axis=1))
            return self._seq, self._jpeg, self._caption

    def close(self) -> None:
        with self._changed:
            self.closed = True
            self._changed.notify_all()


class TeleopViewHandler(LocalPageHandler):
    static_dirs = (Path(__file__).with_name("static"), STATIC)

    server: TeleopViewServer

    def do_GET(self):  # noqa: N802 (http.server's naming)
        url = urlsplit(self.path)
        routes: dict[str, Callable[[], None]] = {
            "/api/info": lambda: self._send_json(self.server.info),
            "/api/frame": lambda: self._send_frame(parse_qs(url.query)),
        }
        self._guarded(routes.get(url.path) or (lambda: self._send_static(url.path)))

    def do_POST(self):  # noqa: N802
        if urlsplit(self.path).path != "/api/keys":
            self._send_error(RequestError(HTTPStatus.NOT_FOUND, f"no such endpoint: POST {self.path}"))
            return
        self._guarded(self._keys)

    def _send_frame(self, query: dict[str, list[str]]) -> None:
        try:
            after = int(query.get("after", ["0"])[-1])
        except ValueError as e:
            raise RequestError(HTTPStatus.BAD_REQUEST, "expected /api/frame?after=<frame number>") from e
        frame = self.server.board.newer_than(after)
        if frame is None:
            self._send(HTTPStatus.NO_CONTENT, "image/jpeg", b"")
            return
        seq, jpeg, caption = frame
        headers = {"X-Frame-Seq": str(seq), **{f"X-{k}": v for k, v in caption.items()}}
        self._send(HTTPStatus.OK, "image/jpeg", jpeg, headers=headers)

    def _keys(self) -> None:
        keys = self.server.keys
        if keys is None:
            raise RequestError(HTTPStatus.CONFLICT, "this session is not driven from the page's keys")
        held = self._read_json().get("held")
        if not isinstance(held, list) or not all(isinstance(k, str) for k in held):
            raise RequestError(HTTPStatus.BAD_REQUEST, 'expected {"held": ["<key name>", …]}')
        keys.update(held)
        self._send_json({"held": sorted(held)})


class TeleopViewServer(LocalPageServer):
    def __init__(self, board: FrameBoard, info: dict, keys: BrowserKeys | None, host: str, port: int):
        super().__init__(TeleopViewHandler, host, port)
        self.board, self.info, self.keys = board, info, keys


class WebView(View):
    """The cameras on a local page, served from a thread for as long as the view is open.

    Args:
        device: the teleop device; a `BrowserKeys` is fed the keys held on the page.
        host, port: where to serve (port 0: any free one). The page has no login: keep it local.
    """

    def __init__(self, device=None, host: str = "127.0.0.1", port: int = 8766):
        self.board = FrameBoard()
        key_device = keys_of(device)
        keys = key_device if isinstance(key_device, BrowserKeys) else None
        info = {
            "cameras": list(CAMERAS),
            "keys": describe_keymap(key_device.keymap) if key_device is not None else "",
            "browser_keys": keys is not None,
        }
        try:
            self.server = TeleopViewServer(self.board, info, keys, host, port)
        except OSError as e:
            raise TeleopUnavailableError(
                f"cannot serve the live view on {host}:{port} ({e.strerror}): pass another "
                "--teleop.view_port, or --teleop.view=none"
            ) from e
        self._thread = threading.Thread(target=self.server.serve_forever, name="teleop-view", daemon=True)
        self._thread.start()
        self._next_render = float("-inf")
        logger.info("teleop live view: open %s", self.url)

    @property
    def url(self) -> str:
        return self.server.url

    def show(self, env, observation: dict | None, episode: int | None = None) -> None:
        if not self.board.watched():
            return  # nobody is looking: no rendering, no copies
        images = (observation or {}).get("pixels")
        if images is None:  # a state-only env, or an undo: render the cameras, sparingly
            start = time.perf_counter()
            if observation is not None and start < self._next_render:
                return
            images = {c: env.render_camera(c) for c in CAMERAS}
            took = time.perf_counter() - start
            self._next_render = start + max(1.0 / RENDER_FPS, took / RENDER_SHARE)
        caption = {"Sim-Time": f"{env.data.time:.2f}"}
        if episode is not None:
            caption["Episode"] = str(episode)
        self.board.publish([images[c] for c in CAMERAS], caption)

    def close(self) -> None:
        if self.board.closed:
            return
        watched = self.board.watched()
        self.board.close()  # answers waiting requests (410) so that their threads end
        if watched:  # let the page's next request hear that teleop has ended, not find the port shut
            self.board.farewell.wait(FAREWELL_WAIT)
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=5)


class MujocoView(View):
    """MuJoCo's own interactive viewer (`mujoco.viewer.launch_passive`), synced after every step."""

    def __init__(self, **_: object):
        if not has_display():
            raise TeleopUnavailableError(
                "--teleop.view=mujoco needs a display (DISPLAY or WAYLAND_DISPLAY is unset): "
                "use --teleop.view=web and open the page it prints"
            )
        self._viewer = None

    def show(self, env, observation: dict | None, episode: int | None = None) -> None:
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(
                env.model, env.data, show_left_ui=False, show_right_ui=False
            )
            # Opens on the front camera, the policy's view; Esc frees the camera, [ and ] cycle cameras.
            self._viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self._viewer.cam.fixedcamid = env.model.camera("front").id
        if self._viewer.is_running():  # the operator may close the window; teleop goes on
            self._viewer.sync()

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def keys_of(device) -> KeyDevice | None:
    """The keys a device reads: a key device itself, or a leader arm's undo/done keys."""
    keys = device if isinstance(device, KeyDevice) else getattr(device, "keys", None)
    return keys if isinstance(keys, KeyDevice) else None


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# --teleop.view=<kind> → the view's class (None: no view); "auto" is resolved by `resolve_view`.
VIEWS: dict[str, type[View] | None] = {"web": WebView, "mujoco": MujocoView, "none": None}


VIEW_KINDS = ("auto", *VIEWS)


def check_view(kind: str) -> None:
    if kind not in VIEW_KINDS:
        raise ValueError(f"unknown teleop view {kind!r}; choose one of: {', '.join(VIEW_KINDS)}")


def resolve_view(kind: str, device=None) -> str:
    """`kind` with "auto" made concrete: MuJoCo's viewer on a desktop, the web page elsewhere.

    Keys typed on the page (`BrowserKeys`, alone or as a leader arm's event keys) need the page, so
    they always get the web view.
    """
    check_view(kind)
    if isinstance(keys_of(device), BrowserKeys):
        if kind not in ("auto", "web"):
            raise ValueError(
                f"--teleop.type=browser reads keys from the web page: use --teleop.view=web, not {kind}"
            )
        return "web"
    if kind == "auto":
        return "mujoco" if has_display() else "web"
    return kind


def make_view(kind: str, device=None, **options) -> View | None:
    """The view `kind` ("auto", "web", "mujoco", "none") for a session driven by `device`."""
    view = VIEWS[resolve_view(kind, device)]
    return None if view is None else view(device=device, **options)
