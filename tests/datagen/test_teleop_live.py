"""Live teleop: steps paced to the wall clock, the cameras on a local page (headless Chromium), MuJoCo's
viewer where a display exists, and devices and the page's port released on every way out."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from lerobot_juicer.datagen.teleop import (
    TELEOP_DEVICES,
    BrowserKeys,
    ScriptedKeys,
    TeleopClosedError,
    TeleopUnavailableError,
    make_teleop_expert,
)
from lerobot_juicer.datagen.teleop.live import Pacer, TeleopSession
from lerobot_juicer.datagen.teleop.view import View, make_view, resolve_view
from lerobot_juicer.envs.env import JuicerEnv
from tests.browser import INSTALL_HINT, BrowserPage, chromium

SEED = 3
FPS = 30
SIZE = 64  # camera size of the envs the page shows


class ClockView(View):
    """Notes the wall-clock time of every picture the session shows (after each reset, step, undo)."""

    def __init__(self):
        self.times: list[float] = []

    def show(self, env, observation, episode=None):
        self.times.append(time.perf_counter())


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_is_free(port: int) -> bool:
    """Whether a server could listen on `port` now (as http.server binds: SO_REUSEADDR, so connections
    the closed server left in TIME_WAIT do not count; a socket still listening does)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


# --- pacing -------------------------------------------------------------------------------------------


def test_a_paced_episode_takes_its_frames_in_wall_clock_time():
    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state", fps=FPS)
    n_keys = 45
    clock = ClockView()
    with TeleopSession(make_teleop_expert("scripted", steps=["w"] * n_keys), view="none") as session:
        session.views.append(clock)
        episode = session(env, seed=SEED)
    env.close()
    # One picture at the reset and one after each recorded step (the keys, then the settle frames).
    assert len(clock.times) == len(episode) + 1 and len(episode) >= n_keys
    # Pacing starts with the first step; from then on frame k is shown k / fps after frame 0's step.
    shown = np.asarray(clock.times[1:])
    elapsed = shown - shown[0]
    due = np.arange(len(elapsed)) / FPS  # the frames' dataset timestamps, less the first
    assert elapsed[-1] == pytest.approx(due[-1], rel=0.05)
    assert np.abs(elapsed - due).max() < 0.05 * due[-1]  # on time throughout, not only on average


def test_the_live_session_records_what_the_plain_recorder_does():
    """Pacing and views only wait and look: the same keys (with an undo) give the same episode, bit for bit."""
    from lerobot_juicer.datagen.recording.episode import Source
    from lerobot_juicer.datagen.recording.producers import ExpertProducer

    steps = ["w"] * 15 + ["space"] + ["e"] * 9 + ["u"] + ["a"] * 10 + ["enter"]
    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state", fps=FPS)
    plain_expert = make_teleop_expert("scripted", steps=steps)
    plain = ExpertProducer(lambda env: plain_expert)(env, seed=SEED)
    with TeleopSession(make_teleop_expert("scripted", steps=steps), view="none", realtime=False) as session:
        live = session(env, seed=SEED)
    env.close()
    assert len(live) == len(plain) == 25 + 5  # 35 steps less 10 undone, then 5 settle frames
    for a, b in zip(live.frames, plain.frames, strict=True):
        np.testing.assert_array_equal(a.action, b.action)
        np.testing.assert_array_equal(a.sim_state, b.sim_state)
    assert live.source is Source.TELEOP


def test_the_pacer_makes_up_a_slow_step_and_restarts_after_a_stall():
    pacer = Pacer(fps=50, max_lag=0.25)
    start = time.perf_counter()
    pacer.wait()
    time.sleep(0.05)  # one step 2.5 frames late: the next waits return at once until on schedule
    for _ in range(9):
        pacer.wait()
    assert time.perf_counter() - start == pytest.approx(10 / 50, abs=0.02)  # not 0.25 s: made up
    assert pacer.restarts == 0
    time.sleep(0.3)  # a stall longer than max_lag: a new schedule from now, not 15 frames at once
    pacer.wait()
    assert pacer.restarts == 1
    restarted = time.perf_counter()
    pacer.wait()
    assert 0.015 < time.perf_counter() - restarted < 0.05  # one frame on the new schedule, not at once


# --- the web page -------------------------------------------------------------------------------------


@pytest.fixture
def browser():
    with chromium("900,700") as driver:
        yield driver


class LivePage(BrowserPage):
    """The live view in the browser: the frame counter and the pixels of the picture shown."""

    def seq(self) -> int:
        return int(self.status("seq") or 0)

    def until_seq(self, seq: int) -> int:
        self.wait.until(lambda _: self.seq() >= seq)
        return self.seq()

    def pixels(self) -> np.ndarray:
        """The picture on the page as the browser decoded it (RGBA, from a canvas).

        Read in one script, retried while the image is between two frames (a new source not yet
        decoded has width 0), so a frame arriving between the check and the read cannot break it.
        """
        width, height, data = self.wait.until(
            lambda _: self.driver.execute_script(
                """const img = document.getElementById('frame');
                if (!img.complete || img.naturalWidth === 0) return null;
                const canvas = document.createElement('canvas');
                canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
                const context = canvas.getContext('2d');
                context.drawImage(img, 0, 0);
                return [canvas.width, canvas.height,
                        Array.from(context.getImageData(0, 0, canvas.width, canvas.height).data)];"""
            )
        )
        return np.asarray(data, dtype=np.float64).reshape(height, width, 4)

    def press(self, key, seconds: float) -> None:
        from selenium.webdriver.common.action_chains import ActionChains

        ActionChains(self.driver).key_down(key).perform()
        time.sleep(seconds)
        ActionChains(self.driver).key_up(key).perform()


def record_in_thread(session, obs_type="state"):
    """Records one episode in a thread of its own (the env, and its renderer, are made there)."""
    result = {}

    def run():
        env = JuicerEnv(
            task="peg_in_hole", robot="so100", obs_type=obs_type, image_size=(SIZE, SIZE), fps=FPS
        )
        try:
            result["episode"] = episode = session(env, seed=SEED)
            result["tcp"] = env.ee_pose()[:3]
            env.set_state(episode.frames[0].sim_state)
            result["start_tcp"] = env.ee_pose()[:3]
        except BaseException as e:  # re-raised by the test
            result["error"] = e
        finally:
            env.close()

    thread = threading.Thread(target=run, daemon=True)  # a failed test must not keep pytest from exiting
    thread.start()
    return thread, result


@pytest.mark.parametrize("obs_type", ["state", "pixels_agent_pos"])
def test_the_page_shows_the_cameras_moving_while_keys_are_sent(browser, obs_type):
    # Still for 20 frames, then 6 s of motion: time for a slow browser to catch several frames of it.
    keys = make_teleop_expert("scripted", steps=[[]] * 20 + ["w"] * 60 + ["e"] * 60 + ["a"] * 60)
    session = TeleopSession(keys, view="web", port=0)
    with session:
        page = LivePage(browser, session.urls[0])
        thread, result = record_in_thread(session, obs_type)
        first = page.until_seq(1)
        before = page.pixels()
        assert before.shape == (SIZE, 2 * SIZE, 4)  # front and wrist side by side
        # 30 pictures on: 1 s of motion with camera observations, 2 s when rendered (capped at 15 fps).
        page.wait.until(lambda _: page.seq() >= first + 30 or not thread.is_alive())
        assert page.seq() > first
        after = page.pixels()
        thread.join(timeout=60)
        assert "error" not in result, result.get("error")
    assert np.abs(after - before)[..., :3].mean() > 2.0  # the arm moved in the picture
    page.wait.until(lambda _: browser.find_element("id", "status").get_attribute("data-ended") == "true")


def test_keys_held_on_the_page_drive_the_arm(browser):
    from selenium.webdriver.common.keys import Keys

    session = TeleopSession(make_teleop_expert("browser"), view="auto", port=0)
    with session:
        page = LivePage(browser, session.urls[0])
        assert "Keys typed on this page drive the arm" in browser.find_element("id", "keys-note").text
        thread, result = record_in_thread(session)
        page.until_seq(1)  # the reset's picture: nothing is stepped or recorded before the first key
        start = page.pixels()
        page.press("w", 1.0)  # forward for a second: ~30 steps of 4 mm
        page.until_seq(page.seq() + 1)  # a picture rendered after the motion (renders are rationed)
        moved = page.pixels()
        page.press(Keys.ENTER, 0.2)  # done
        thread.join(timeout=60)
        assert "error" not in result, result.get("error")
    moved_tcp = result["tcp"] - result["start_tcp"]
    assert moved_tcp[0] > 0.05  # forward, as `w` means…
    assert np.abs(moved_tcp[1:]).max() < 0.02  # …and nowhere else
    assert np.abs(moved - start)[..., :3].mean() > 1.0  # and the page showed it


def test_the_key_endpoint_refuses_bad_requests():
    with TeleopSession(make_teleop_expert("scripted", steps=[]), view="web", port=0) as plain:
        assert _post(plain.urls[0], {"held": ["w"]})[0] == 409  # the page's keys drive nothing here
    session = TeleopSession(make_teleop_expert("browser"), view="web", port=0)
    with session:
        url = session.urls[0]
        assert _post(url, {"held": "w"})[0] == 400
        assert _post(url, {"held": ["w"]}, content_type="text/plain")[0] == 415  # no cross-site posts
        assert _post(url, {"held": ["w", "space"]}) == (200, {"held": ["space", "w"]})
        assert session.expert.device.poll().motion[0] == 1.0  # the device got them


def _post(url, payload, content_type="application/json"):
    request = urllib.request.Request(
        url + "api/keys", json.dumps(payload).encode(), {"Content-Type": content_type}, method="POST"
    )
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_a_tap_between_two_steps_is_not_lost():
    keys = BrowserKeys()
    keys.update(["w"])
    keys.update([])  # released before the next step
    assert keys.poll().motion[0] == 1.0
    assert keys.poll().motion[0] == 0.0
    keys.update(["space"])
    assert keys.poll().gripper == "toggle"
    assert keys.poll().gripper == "stay"  # still held: one press


def test_an_episode_waiting_for_the_first_key_ends_when_the_session_closes():
    session = TeleopSession(make_teleop_expert("browser"), view="web", port=0)
    thread, result = record_in_thread(session)
    time.sleep(1.0)  # the episode is reset and waits for the page's first key
    assert thread.is_alive()
    session.close()
    thread.join(timeout=10)
    assert not thread.is_alive()
    assert isinstance(result.get("error"), TeleopClosedError)


# --- views and their flags ----------------------------------------------------------------------------


def test_views_follow_the_display(monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert resolve_view("auto") == "web"
    with pytest.raises(TeleopUnavailableError, match="needs a display.*--teleop.view=web"):
        make_view("mujoco")
    monkeypatch.setenv("DISPLAY", ":0")
    assert resolve_view("auto") == "mujoco"
    assert resolve_view("auto", BrowserKeys()) == "web"  # the page's keys need the page…
    leader = make_teleop_expert(
        "so100_leader", port="/dev/null", keys=BrowserKeys(), calibration_dir=tmp_path
    ).device  # LeRobot's own leader class, never connected
    assert resolve_view("auto", leader) == "web"  # …also as a leader arm's undo/done keys
    with pytest.raises(ValueError, match="--teleop.view=web"):
        resolve_view("mujoco", BrowserKeys())
    with pytest.raises(ValueError, match="unknown teleop view 'vr'.*auto, web, mujoco, none"):
        resolve_view("vr")


# Runs under xvfb-run in a process of its own: GLFW windows and the test process's EGL renderers apart.
MUJOCO_VIEWER_SCRIPT = """
import json, time
import numpy as np
from PIL import ImageGrab
from lerobot_juicer.datagen.teleop import make_teleop_expert
from lerobot_juicer.datagen.teleop.live import TeleopSession
from lerobot_juicer.datagen.teleop.view import View
from lerobot_juicer.envs.env import JuicerEnv

def screen():
    time.sleep(1.0)  # the viewer draws in a thread of its own
    return np.asarray(ImageGrab.grab(), dtype=np.float64)

class Grab(View):
    def __init__(self):
        self.first = None
    def show(self, env, observation, episode=None):
        if self.first is None:
            self.first = screen()

env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
session = TeleopSession(make_teleop_expert("scripted", steps=["w"] * 20 + ["e"] * 20), view="auto")
with session:
    (viewer,) = session.views
    grab = Grab()
    session.views.append(grab)
    episode = session(env, seed=3)
    last = screen()
    running = viewer._viewer.is_running()
print(json.dumps({
    "view": type(viewer).__name__, "frames": len(episode), "running": running,
    "closed": viewer._viewer is None,
    "lit": float((last.max(axis=2) > 30).mean()),
    "changed": float((np.abs(last - grab.first).max(axis=2) > 40).mean()),
}))
"""


def test_mujoco_viewer_shows_the_scene_where_a_display_exists():
    xvfb_run = shutil.which("xvfb-run")
    if xvfb_run is None:
        pytest.skip(f"xvfb-run not installed (a virtual display): {INSTALL_HINT}")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    run = subprocess.run(
        [xvfb_run, "-a", "-s", "-screen 0 800x600x24", sys.executable, "-c", MUJOCO_VIEWER_SCRIPT],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["view"] == "MujocoView" and result["frames"] >= 40  # "auto" chose it: a display exists
    assert result["running"] and result["closed"]  # open while teleoperating, closed with the session
    assert result["lit"] > 0.2  # the window shows the scene…
    assert result["changed"] > 0.004  # …and the arm moving in it (a still scene changes no pixel)


def test_a_bad_view_flag_fails_at_parsing_with_the_choices():
    import draccus

    from lerobot_juicer.datagen.demos import DemosConfig

    cfg = draccus.parse(
        DemosConfig, args=["--teleop.type=browser", "--teleop.view=web", "--teleop.view_port=0"]
    )
    assert (cfg.teleop.type, cfg.teleop.view, cfg.teleop.view_port, cfg.teleop.realtime) == (
        "browser",
        "web",
        0,
        True,
    )
    with pytest.raises(draccus.utils.ParsingError) as info:
        draccus.parse(DemosConfig, args=["--teleop.view=vr"])
    cause = info.value
    while cause.__cause__ is not None:
        cause = cause.__cause__
    assert "unknown teleop view 'vr'; choose one of: auto, web, mujoco, none" in str(cause)


def test_a_busy_port_fails_with_what_to_do():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        expert = make_teleop_expert("scripted", steps=[])
        with pytest.raises(TeleopUnavailableError, match="--teleop.view_port"):
            TeleopSession(expert, view="web", port=port)


# --- closing ------------------------------------------------------------------------------------------


class FailingKeys(ScriptedKeys):
    """Scripted keys that fail at step 5 the way a device can (`error`), after checking the page is up."""

    error: type[BaseException] = RuntimeError
    port: int = 0
    instances: list[FailingKeys] = []

    def __init__(self, **_):
        super().__init__(["w"] * 20)
        self.disconnects, self.page_was_up = 0, False
        FailingKeys.instances.append(self)

    def disconnect(self):
        self.disconnects += 1

    def _held(self):
        if self._next == 5:
            with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/api/info", timeout=10) as response:
                self.page_was_up = response.status == 200
            raise self.error("the device failed mid-episode")
        return super()._held()


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_the_device_and_the_page_are_closed_when_an_episode_fails(tmp_path, monkeypatch, error):
    from lerobot_juicer.datagen.dataset.config import DatasetConfig
    from lerobot_juicer.datagen.demos import DemosConfig, TeleopConfig, run

    port = free_port()
    monkeypatch.setattr(FailingKeys, "error", error)
    monkeypatch.setattr(FailingKeys, "port", port)
    monkeypatch.setattr(FailingKeys, "instances", [])
    monkeypatch.setitem(TELEOP_DEVICES, "failing", FailingKeys)
    cfg = DemosConfig(
        teleop=TeleopConfig(type="failing", view="web", view_port=port),
        dataset=DatasetConfig(num_episodes=1, repo_id="test/teleop_fails", root=tmp_path / "ds"),
    )
    cfg.env.obs_type = "state"
    with pytest.raises(error, match="failed mid-episode"):
        run(cfg)
    (device,) = FailingKeys.instances
    assert device.page_was_up and device.disconnects >= 1
    assert port_is_free(port)
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(f"http://127.0.0.1:{port}/api/info", timeout=5)
