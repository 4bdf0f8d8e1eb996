import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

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
