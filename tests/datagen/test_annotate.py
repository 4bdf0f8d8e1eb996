"""juicer-annotate: `--auto` proposals, the page driven in a real headless Chromium, the API, the errors."""

import io
import json
import shutil
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.annotation.annotate import (
    AnnotateConfig,
    AnnotateError,
    annotate,
    open_dataset,
    propose,
)
from lerobot_juicer.datagen.annotation.flags import BOTTLENECK, write_bottlenecks
from lerobot_juicer.datagen.annotation.web import AnnotateServer, AnnotationSession
from lerobot_juicer.datagen.dataset.config import DatasetConfig, DatasetRef, GenerationConfig
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.testing.doubles import HoldPoseFactory, record_holding_episodes
from tests.browser import BrowserPage, chromium

SIZE = 32
HOLD_STEPS = 8  # + 5 settle frames: 13 frames per episode


@pytest.fixture(scope="module")
def hold_dataset(tmp_path_factory):
    """Two short episodes holding the home pose: frames to scrub, and nothing to propose."""
    root = tmp_path_factory.mktemp("hold") / "ds"
    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", observation_height=SIZE, observation_width=SIZE)
    env_kwargs = env_cfg.sim_kwargs()
    generate(
        GenerationConfig(
            dataset=DatasetConfig(repo_id="test/annotate", root=root, num_episodes=2),
            keep_failures=True,
            max_attempts=1,
        ),
        {**env_kwargs, "task": env_cfg.task},
        env_cfg.dataset_features(),
        env_cfg.fps,
        "so100_follower",
        ExpertProducer(HoldPoseFactory(HOLD_STEPS)),
        generator="test",
    )
    return root


@pytest.fixture(scope="module")
def state_only_dataset(tmp_path_factory):
    """What the main job records: no cameras, only joints, part poses and `sim_state`."""
    root = tmp_path_factory.mktemp("state_only") / "ds"
    record_holding_episodes(root, "test/annotate", steps=HOLD_STEPS, obs_type="state")
    return root


@pytest.fixture
def hold_root(hold_dataset, tmp_path):
    """A private copy: saving rewrites the dataset folder."""
    return shutil.copytree(hold_dataset, tmp_path / "hold")


@pytest.fixture
def peg_root(peg_demos, tmp_path):
    """The quickstart's scripted peg-in-hole episodes (grasp, transfer, insertion), private copy."""
    return shutil.copytree(peg_demos, tmp_path / "peg")


@contextmanager
def serving(root):
    """The annotation server on a free port, in a thread, as `juicer-annotate` would run it."""
    dataset = open_dataset(AnnotateConfig(dataset=DatasetRef(repo_id="test/annotate", root=root)))
    server = AnnotateServer(AnnotationSession(dataset, propose), "127.0.0.1", 0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


def _flags(root) -> dict[int, list[int]]:
    """Episode → flagged frames, read with stock LeRobot (nothing of ours)."""
    ds = LeRobotDataset("test/annotate", root=root)
    table = ds.hf_dataset.with_format("numpy")
    flagged = np.asarray(table[BOTTLENECK]).reshape(-1) == 1
    episodes, frames = np.asarray(table["episode_index"]), np.asarray(table["frame_index"])
    out: dict[int, list[int]] = {}
    for ep, fr in zip(episodes[flagged], frames[flagged], strict=True):
        out.setdefault(int(ep), []).append(int(fr))
    return out


def _gripper_close_starts(root) -> list[int]:
    """First frame of each episode at which the recorded gripper command starts to fall (the grasp)."""
    table = LeRobotDataset("test/annotate", root=root).hf_dataset.with_format("numpy")
    episodes, gripper = np.asarray(table["episode_index"]), np.asarray(table["action"])[:, -1]
    return [int(np.flatnonzero(np.diff(gripper[episodes == ep]) < 0)[0]) + 1 for ep in np.unique(episodes)]


# --- --auto -------------------------------------------------------------------------------------------


def _auto_annotate_cli(root: str) -> subprocess.CompletedProcess:
    """`juicer-annotate --auto=true` on a dataset folder, as a user runs it."""
    command = [str(Path(sys.executable).with_name("juicer-annotate")), "--auto=true"]
    flags = ["--dataset.repo_id=test/annotate", f"--dataset.root={root}"]
    return subprocess.run(command + flags, capture_output=True, text=True, timeout=300)


def test_auto_proposes_a_bottleneck_shortly_before_the_gripper_closes(peg_root):
    run = _auto_annotate_cli(f"{peg_root}")
    assert run.returncode == 0, run.stderr
    flags = _flags(peg_root)
    for ep, close in enumerate(_gripper_close_starts(peg_root)):
        assert any(close - 5 <= f < close for f in flags[ep]), (ep, flags[ep], close)
        assert max(flags[ep]) > close  # and one where the insertion begins, after the grasp


def test_auto_keeps_hand_marks_unless_replace(peg_root):
    write_bottlenecks(LeRobotDataset("test/annotate", root=peg_root), {0: [1]})
    ref = DatasetRef(repo_id="test/annotate", root=peg_root)
    annotate(AnnotateConfig(dataset=ref, auto=True))
    proposed = set(_flags(peg_root)[0]) - {1}
    assert 1 in _flags(peg_root)[0] and proposed
    annotate(AnnotateConfig(dataset=ref, auto=True, replace=True))
    assert set(_flags(peg_root)[0]) == proposed


# --- errors -------------------------------------------------------------------------------------------


def _plain_dataset(root, frames: int) -> None:
    """A LeRobotDataset as a real robot would record it: no `sim_state`, no env sidecar."""
    ds = LeRobotDataset.create(
        "test/annotate",
        fps=30,
        features={"action": {"dtype": "float32", "shape": (2,), "names": None}},
        root=root,
        use_videos=False,
    )
    for _ in range(frames):
        ds.add_frame({"action": np.zeros(2, np.float32), "task": "wave"})
    if frames:
        ds.save_episode()
    ds.finalize()


def test_dataset_without_sim_state_exits_nonzero_saying_why(tmp_path):
    _plain_dataset(tmp_path / "real", frames=3)
    run = _auto_annotate_cli(f"{tmp_path / 'real'}")
    assert run.returncode == 1
    assert "juicer-annotate: " in run.stderr and "no `sim_state` column" in run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize(
    ("setup", "expected"),
    [
        (lambda root: None, "no LeRobot dataset at"),
        (lambda root: _plain_dataset(root, frames=0), "has no episodes"),
        (lambda root: _plain_dataset(root, frames=2), "no `sim_state` column"),
    ],
    ids=["missing", "empty", "no-sim-state"],
)
def test_unusable_datasets_are_refused_before_serving(tmp_path, setup, expected):
    root = tmp_path / "ds"
    setup(root)
    with pytest.raises(AnnotateError, match=expected):
        annotate(AnnotateConfig(dataset=DatasetRef(repo_id="test/annotate", root=root), port=0))


def test_episode_flag_out_of_range_is_refused(hold_root):
    with pytest.raises(AnnotateError, match=r"--episode=5: the dataset has episodes 0\.\.1"):
        annotate(AnnotateConfig(dataset=DatasetRef(repo_id="test/annotate", root=hold_root), episode=5))


# --- the JSON API -------------------------------------------------------------------------------------

LOCAL = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # never through an http_proxy


def _request(url, data=None, content_type="application/json"):
    headers = {"Content-Type": content_type} if data is not None else {}
    request = urllib.request.Request(url, data=data, headers=headers)
    try:
        with LOCAL.open(request, timeout=120) as response:
            return response.status, response.headers.get_content_type(), response.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers.get_content_type(), e.read()


def test_api_lists_serves_frames_saves_and_rejects_bad_requests(hold_root):
    with serving(hold_root) as server:
        status, _, body = _request(server.url + "api/episodes")
        info = json.loads(body)
        assert status == 200 and info["cameras"] == ["front", "wrist"]
        assert [(e["index"], e["length"], e["marks"]) for e in info["episodes"]] == [(0, 13, []), (1, 13, [])]
        status, kind, image = _request(server.url + "api/frame?episode=1&frame=12")
        assert (status, kind, image[:2]) == (200, "image/jpeg", b"\xff\xd8")
        from PIL import Image

        assert Image.open(io.BytesIO(image)).size == (2 * SIZE, SIZE)  # front | wrist
        assert _request(server.url + "api/frame?episode=1&frame=13")[0] == 404
        assert _request(server.url + "api/frame?episode=x")[0] == 400
        assert json.loads(_request(server.url + "api/proposals")[2]) == {
            "proposals": {"0": [], "1": []},
            "error": None,
        }

        save = server.url + "api/save"
        assert _request(save, b'{"marks": {"1": [2, 40]}}')[0] == 400  # frame 40 is past the end
        assert _request(save, b'{"marks": [1]}')[0] == 400
        assert _request(save, b'{"marks": {"1": [2]}}', content_type="text/plain")[0] == 415
        status, _, body = _request(save, b'{"marks": {"1": [2, 2, 7]}}')
        assert status == 200 and json.loads(body) == {"marks": {"1": [2, 7]}}
        assert _request(server.url + "static/annotate.js")[1] == "text/javascript"
        assert _request(server.url + "static/missing.js")[0] == 404
    assert _flags(hold_root) == {1: [2, 7]}


def test_api_renders_a_state_only_dataset_from_its_sim_state(state_only_dataset):
    from PIL import Image

    from lerobot_juicer.datagen.dataset.pictures import RENDER_SIZE
    from lerobot_juicer.envs.env import JuicerEnv

    assert LeRobotDataset("test/annotate", root=state_only_dataset).meta.camera_keys == []
    with serving(state_only_dataset) as server:
        info = json.loads(_request(server.url + "api/episodes")[2])
        assert info["cameras"] == ["front", "wrist"] and info["rendered"] is True
        status, kind, body = _request(server.url + "api/frame?episode=0&frame=12")
    assert (status, kind) == (200, "image/jpeg")
    image = np.asarray(Image.open(io.BytesIO(body)).convert("RGB"), dtype=np.float64)
    assert image.shape == (RENDER_SIZE, 2 * RENDER_SIZE, 3) and image.std() > 20  # a scene, not a blank
    # The recorded state, as a fresh env of the public config draws it: front | wrist, same frame.
    state = LeRobotDataset("test/annotate", root=state_only_dataset)[12]["sim_state"].numpy()
    env = JuicerEnv(**JuicerAssemblyEnvConfig(task="peg_in_hole", obs_type="state").sim_kwargs())
    env.reset(seed=0)
    views = env.render_state(state.astype(np.float64), size=(RENDER_SIZE, RENDER_SIZE))
    expected = np.concatenate([views["front"], views["wrist"]], axis=1).astype(np.float64)
    assert np.abs(image - expected).mean() < 4  # JPEG error only


# --- the page, in headless Chromium -------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    with chromium("1200,900") as driver:
        yield driver


class Page(BrowserPage):
    """The annotation page in the browser: keys in, status line out."""

    def __init__(self, driver, url):
        super().__init__(driver, url)
        self.until(lambda: self.status("frame") is not None)  # loaded: keys are listened to

    def text(self, element_id):
        return self.driver.find_element("id", element_id).text

    def press(self, *keys, shift=False):
        from selenium.webdriver.common.action_chains import ActionChains
        from selenium.webdriver.common.keys import Keys

        chain = ActionChains(self.driver)
        if shift:
            chain.key_down(Keys.SHIFT)
        for key in keys:
            chain.send_keys(getattr(Keys, key, key))  # "ARROW_RIGHT" or a letter
        if shift:
            chain.key_up(Keys.SHIFT)
        chain.perform()

    def at(self, episode, frame):
        self.until(lambda: (self.status("episode"), self.status("frame")) == (str(episode), str(frame)))

    def ticks(self, kind):
        return sorted(
            int(t.get_attribute("data-frame"))
            for t in self.driver.find_elements("css selector", f".tick.{kind}")
        )

    def save(self):
        self.press("s")
        self.until(lambda: self.text("message").startswith(("saved", "save failed")))
        assert self.text("message").startswith("saved"), self.text("message")
        assert self.status("dirty") == "false"


def test_page_marks_a_frame_with_the_keyboard_and_saves_it(browser, hold_root):
    with serving(hold_root) as server:
        page = Page(browser, server.url)
        page.at(0, 0)
        assert page.status("dirty") == "false"
        page.until(
            lambda: browser.execute_script("return document.getElementById('frame').naturalWidth") == 2 * SIZE
        )

        page.press("ARROW_RIGHT", "ARROW_RIGHT", "ARROW_RIGHT", "ARROW_RIGHT", "ARROW_RIGHT", "m")
        page.at(0, 5)
        assert page.ticks("mark.unsaved") == [5] and page.status("dirty") == "true"
        page.press("z")  # undo: episode 0 ends up unmarked
        page.until(lambda: page.ticks("mark") == [])

        page.press("n", "END")
        page.at(1, 12)
        page.press("ARROW_LEFT", shift=True)  # jump 10 back
        page.at(1, 2)
        page.press("ARROW_RIGHT", "m", "ARROW_RIGHT", "m", "u")  # mark 3; mark 4 and take it back
        page.at(1, 4)
        assert page.ticks("mark") == [3] and "bottleneck" not in page.text("flags")
        page.press("HOME")
        page.at(1, 0)
        page.save()
        assert page.ticks("mark") == [3] and page.ticks("mark.unsaved") == []
        page.press("p")
        page.at(0, 0)
    assert _flags(hold_root) == {1: [3]}  # exactly that frame, read back with stock LeRobot


def test_page_shows_proposals_apart_from_marks_and_accepts_one(browser, peg_root):
    with serving(peg_root) as server:
        page = Page(browser, server.url + "?episode=1")  # what `--episode=1` opens
        page.at(1, 0)
        page.until(lambda: len(page.ticks("proposal")) >= 2)  # computed lazily, in the background
        proposals = page.ticks("proposal")
        assert page.ticks("mark") == [] and "proposals in the dataset" in page.text("summary")
        page.press("]")  # to the first proposal
        page.at(1, proposals[0])
        assert "proposed" in page.text("flags") and "bottleneck" not in page.text("flags")
        page.press("m")  # marking a proposed frame accepts it
        page.until(lambda: "bottleneck" in page.text("flags"))
        page.save()
    close = _gripper_close_starts(peg_root)[1]
    assert _flags(peg_root) == {1: [proposals[0]]} and close - 5 <= proposals[0] < close


def test_page_shows_a_picture_of_a_state_only_dataset(browser, state_only_dataset, tmp_path):
    root = shutil.copytree(state_only_dataset, tmp_path / "state_only")
    with serving(root) as server:
        page = Page(browser, server.url)
        page.at(0, 0)
        page.until(lambda: browser.execute_script("return document.getElementById('frame').naturalWidth") > 0)
        # The picture's pixels, read back through a canvas (same origin): a rendered scene, not one colour.
        spread = browser.execute_script(
            """
            const img = document.getElementById('frame');
            const canvas = document.createElement('canvas');
            canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
            const ctx = canvas.getContext('2d');
            ctx.drawImage(img, 0, 0);
            const px = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
            let lo = 255, hi = 0;
            for (let i = 0; i < px.length; i += 4) { lo = Math.min(lo, px[i]); hi = Math.max(hi, px[i]); }
            return [img.naturalWidth, img.naturalHeight, hi - lo];
            """
        )
        assert spread[0] == 2 * spread[1] and spread[2] > 100, spread  # front | wrist, with contrast
        assert "could not be loaded" not in page.text("message")
        assert "rendered from sim_state" in page.text("cameras")


def test_page_shows_saved_marks_and_edits_them_again(browser, hold_root):
    write_bottlenecks(LeRobotDataset("test/annotate", root=hold_root), {0: [6]})
    with serving(hold_root) as server:
        page = Page(browser, server.url)
        page.at(0, 0)
        assert page.ticks("mark") == [6] and page.ticks("mark.unsaved") == []  # saved: not "unsaved"
        page.press("]", "u", "END", "m")  # move the mark from frame 6 to the last frame
        page.at(0, 12)
        assert page.ticks("mark") == [12] and page.status("dirty") == "true"
        page.save()
    assert _flags(hold_root) == {0: [12]}


def test_furniture_proposals_are_one_per_insertion_not_per_grasp():
    """JUICER's counts (one_leg 1, square_table 4) are insertions: the leg's grasp and a screw's re-grasps
    of a seated leg are not bottlenecks there, while peg_in_hole keeps its grasp (round_table's and the
    lamp's named grasps: `test_experts.py`, on the experts' episodes)."""
    from dataclasses import replace

    from lerobot_juicer.datagen.annotation.flags import AUTO_ANNOTATION, propose_episode_bottlenecks
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.testing.assembly_states import put_at_assembled_pose

    cfg = JuicerAssemblyEnvConfig(task="one_leg", robot="so100", obs_type="state", screw=True)
    env = JuicerEnv(**cfg.sim_kwargs())
    env.reset(seed=0)
    states = [env.get_state()] * 3  # the leg lying in its row
    leg = env.task_impl.assemblies[0]
    put_at_assembled_pose(env, leg, offset=(0, 0, 0.02))  # the leg's end 2 cm over its socket
    states += [env.get_state()] * 4
    gripper = np.array([60.0, 0.0, 0.0, 0.0, 0.0, 60.0, 0.0])  # a grasp at frame 1, a re-grasp at frame 6
    assert propose_episode_bottlenecks(env, np.stack(states), gripper, AUTO_ANNOTATION["one_leg"]) == [3]
    with_grasps = replace(AUTO_ANNOTATION["one_leg"], grasp_parts=None)
    assert propose_episode_bottlenecks(env, np.stack(states), gripper, with_grasps) == [0, 3, 4]
    # A named part's grasp is marked only where the jaws close on it: here they close on air.
    leg_grasp = replace(AUTO_ANNOTATION["one_leg"], grasp_parts=("leg",))
    assert propose_episode_bottlenecks(env, np.stack(states), gripper, leg_grasp) == [3]
    assert (
        AUTO_ANNOTATION["peg_in_hole"].grasp_parts is None
        and AUTO_ANNOTATION["square_table"].grasp_parts == ()
    )
    env.close()
