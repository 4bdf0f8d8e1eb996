import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.hub import push_dataset
from lerobot_juicer.datagen.runner import GenerationConfig, generate
from lerobot_juicer.datagen.sources import ExpertSource, HoldPoseFactory
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("hub") / "ds"
    env_cfg = JuicerAssemblyEnvConfig(observation_height=32, observation_width=32)
    kwargs = {k: v for k, v in env_cfg.gym_kwargs.items() if k != "max_episode_steps"} | {
        "task": env_cfg.task
    }
    gen = GenerationConfig(num_episodes=1, repo_id="me/demos", root=root, keep_failures=True)
    generate(
        gen,
        kwargs,
        env_cfg.dataset_features(),
        30,
        "so100_follower",
        ExpertSource(HoldPoseFactory(4)),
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
