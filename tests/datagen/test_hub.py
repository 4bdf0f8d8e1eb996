import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.dataset import hub
from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.dataset.hub import push_dataset
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.testing.doubles import HoldPoseFactory


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("hub") / "ds"
    env_cfg = JuicerAssemblyEnvConfig(observation_height=32, observation_width=32)
    kwargs = env_cfg.sim_kwargs()
    gen = GenerationConfig(
        dataset=DatasetConfig(repo_id="me/demos", root=root, num_episodes=1), keep_failures=True
    )
    generate(
        gen,
        kwargs,
        env_cfg.dataset_features(),
        30,
        "so100_follower",
        ExpertProducer(HoldPoseFactory(4)),
        generator="test",
    )
    return root


def test_push_retries_then_succeeds(dataset_root, monkeypatch):
    calls = []

    def flaky_push(self, **kwargs):
        calls.append(kwargs)
        if len(calls) < 3:
            raise ConnectionError("network down")

    monkeypatch.setattr(LeRobotDataset, "push_to_hub", flaky_push)
    assert push_dataset(dataset_root, "me/demos", private=True, card="# card", backoff_s=0)
    assert len(calls) == 3
    assert calls[-1]["private"] is True and calls[-1]["dataset_description"] == "# card"


def test_push_failure_is_reported_and_local_data_kept(dataset_root, monkeypatch, caplog):
    def down(self, **kwargs):
        raise ConnectionError("offline")

    monkeypatch.setattr(LeRobotDataset, "push_to_hub", down)
    before = sorted(p.relative_to(dataset_root) for p in dataset_root.rglob("*"))
    assert not push_dataset(dataset_root, "me/demos", private=False, card="# card", retries=2, backoff_s=0)
    assert "could not push" in caplog.text and "hf upload" in caplog.text
    assert sorted(p.relative_to(dataset_root) for p in dataset_root.rglob("*")) == before
    assert LeRobotDataset("me/demos", root=dataset_root).num_episodes == 1


def test_the_push_later_command_is_lerobots_push_with_the_version_tag(dataset_root, monkeypatch, caplog):
    """The printed command, run, pushes through LeRobot's `push_to_hub`, which creates the `v3.0` tag
    `LeRobotDataset(repo_id)` loads; the Hub-CLI alternative tags it too, in the installed CLI's syntax."""

    def offline(self, **kwargs):
        raise OSError("offline")

    monkeypatch.setattr(LeRobotDataset, "push_to_hub", offline)
    assert not push_dataset(dataset_root, "me/demos", private=True, card="# card", retries=1, backoff_s=0)
    lerobot_cmd, hf_cmd = re.findall(r"`([^`]+)`", caplog.text.split("could not push")[1])[:2]

    pushed = []
    monkeypatch.setattr(LeRobotDataset, "push_to_hub", lambda self, **kw: pushed.append((self.root, kw)))
    argv = shlex.split(lerobot_cmd)
    assert argv[:3] == ["python", "-m", hub.PUSH_MODULE]
    assert hub.main(argv[3:])
    ((root, kwargs),) = pushed
    assert Path(root) == dataset_root and kwargs["private"] is True
    assert kwargs.get("tag_version", True)  # LeRobot's push tags the repo with its codebase version
    assert kwargs["dataset_description"] == (dataset_root / "README.md").read_text()

    hf = Path(sys.executable).with_name("hf")
    upload, tag = (shlex.split(part) for part in hf_cmd.split("&&"))
    assert tag[:4] == ["hf", "repos", "tag", "create"] and tag[4:6] == ["me/demos", "v3.0"]
    for command in (upload, tag):
        words = [w for w in command[1:] if not w.startswith("-")]
        subcommand = words[: 1 if command is upload else 3]
        usage = subprocess.run([str(hf), *subcommand, "--help"], capture_output=True, text=True, timeout=60)
        assert usage.returncode == 0, usage.stderr
        for option in (w for w in command if w.startswith("--")):
            assert option in usage.stdout, (option, subcommand)
