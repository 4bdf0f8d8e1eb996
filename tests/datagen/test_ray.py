"""`--ray.address`: the generators' episodes as tasks on a real two-node Ray cluster on this machine (one
CPU per node), the same dataset as without Ray for the same seed, a worker node killed mid-run with nothing
lost or duplicated, and the bad inputs (no cluster there, a node without a package) as one-line errors."""

import os
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig, RayConfig
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.demos import DemosConfig, ScriptedExpertFactory
from lerobot_juicer.datagen.demos import run as run_demos
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.testing.doubles import NodeTaggedProducer
from lerobot_juicer.testing.ray_local import LOOPBACK, add_node, local_cluster

ENV = JuicerAssemblyEnvConfig(task="peg_in_hole", robot="so100", obs_type="state")
EPISODES = 4
STEPS = 40  # short episodes of the real scripted expert, kept whether or not they succeed
SEED = 11


def _gen(root: Path, address: str | None, episodes: int = EPISODES) -> GenerationConfig:
    return GenerationConfig(
        dataset=DatasetConfig(repo_id="test/ray", root=root, num_episodes=episodes),
        seed=SEED,
        keep_failures=True,
        max_attempts=1,
        ray=RayConfig(address=address),
    )


def _producer(**kwargs) -> NodeTaggedProducer:
    return NodeTaggedProducer(ExpertProducer(ScriptedExpertFactory("peg_in_hole"), max_steps=STEPS), **kwargs)


def _generate(gen: GenerationConfig, producer):
    return generate(
        gen, ENV.sim_kwargs(), ENV.dataset_features(), ENV.fps, "so100_follower", producer, generator="test"
    )


def _episodes(root: Path, repo_id: str = "test/ray") -> list[dict[str, np.ndarray]]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    table = LeRobotDataset(repo_id, root=root).hf_dataset.with_format("numpy")
    index = np.asarray(table["episode_index"])
    columns = {k: np.stack(list(table[k])) for k in ("action", "sim_state")}
    return [{k: v[index == e] for k, v in columns.items()} for e in sorted(set(index.tolist()))]


def _assert_same(expected, actual) -> None:
    assert len(actual) == len(expected)
    for i, (a, b) in enumerate(zip(expected, actual, strict=True)):
        np.testing.assert_array_equal(b["action"], a["action"], err_msg=f"episode {i}")
        np.testing.assert_array_equal(b["sim_state"], a["sim_state"], err_msg=f"episode {i}")


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_address_is_one_line_naming_it_and_ray_start(tmp_path, capfd):
    address = f"127.0.0.1:{_closed_port()}"
    cfg = DemosConfig(env=ENV, ray=RayConfig(address=address))
    cfg.dataset = DatasetConfig(repo_id="test/ray", root=tmp_path / "ds", num_episodes=1)
    with pytest.raises(Exception, match="no Ray cluster answers") as caught:
        run_demos(cfg)
    message = str(caught.value)
    assert "\n" not in message and f"--ray.address={address}" in message and "ray start --head" in message
    assert not (tmp_path / "ds").exists() and not (tmp_path / "ds.work").exists()
    assert "ep/s" not in capfd.readouterr().err  # no progress bar was started before the error


def test_ray_flags_are_checked():
    with pytest.raises(ValueError, match="drop --num_workers"):
        GenerationConfig(num_workers=2, ray=RayConfig(address="auto"))
    with pytest.raises(ValueError, match="ray.episodes_per_task"):
        RayConfig(episodes_per_task=0)


@pytest.fixture(scope="module")
def cluster():
    """A head node and a worker node on 127.0.0.1, one CPU each; shut down after the module."""
    with local_cluster(nodes=2) as c:
        yield c


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same episodes without Ray (one local worker)."""
    root = tmp_path_factory.mktemp("plain") / "ds"
    _generate(_gen(root, None), _producer())
    return _episodes(root)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_a_two_node_cluster_writes_the_same_dataset_as_local_workers(cluster, reference, tmp_path):
    started = tmp_path / "started"
    started.mkdir()
    root = tmp_path / "ds"
    assert cluster.address.startswith(f"{LOOPBACK}:")
    assert {n.node_ip_address for n in cluster.list_all_nodes()} == {LOOPBACK}
    report = _generate(_gen(root, cluster.address), _producer(started_dir=str(started), pause_s=1.0))
    assert report.episodes_written == EPISODES and report.attempts == EPISODES
    _assert_same(reference, _episodes(root))
    nodes = {m.name.split("-", 1)[1] for m in started.iterdir()}
    assert len(nodes) == 2, f"the episodes ran on {nodes}, not on both nodes"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_node_without_the_producers_package_is_named_before_any_episode(cluster, tmp_path, monkeypatch):
    # A package installed on this machine only (on the driver's sys.path, not on the nodes').
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "juicer_driver_only.py").write_text(
        textwrap.dedent("""
            from dataclasses import dataclass

            @dataclass
            class DriverOnlyProducer:
                def __call__(self, env, seed, index=0):
                    raise AssertionError("no episode may run")
        """)
    )
    monkeypatch.syspath_prepend(str(tmp_path / "pkg"))
    from juicer_driver_only import DriverOnlyProducer

    root = tmp_path / "ds"
    with pytest.raises(Exception, match="cannot import juicer_driver_only") as caught:
        _generate(_gen(root, cluster.address, episodes=2), DriverOnlyProducer())
    assert "\n" not in str(caught.value) and "Ray node " in str(caught.value)
    assert not list(root.with_name("ds.work").glob("parts/ep-*"))
    sys.modules.pop("juicer_driver_only", None)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_a_worker_node_killed_mid_episode_loses_and_duplicates_nothing(cluster, reference, tmp_path):
    import ray

    worker = next(iter(cluster.worker_nodes))
    started = tmp_path / "started"
    started.mkdir()
    root = tmp_path / "ds"
    killed = {}

    def kill_the_worker_mid_episode():
        """Once the worker node has started an episode whose part is not committed, kill the node."""
        work = root.with_name("ds.work")
        deadline = time.monotonic() + 1200
        while time.monotonic() < deadline:
            for marker in started.iterdir():
                index, node = marker.name.split("-", 1)
                if node == worker.node_id and not (work / "parts" / f"ep-{int(index):06d}").exists():
                    killed["index"] = int(index)
                    cluster.remove_node(worker, allow_graceful=False)
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_the_worker_mid_episode, daemon=True)
    killer.start()
    report = _generate(_gen(root, cluster.address), _producer(started_dir=str(started), pause_s=2.0))
    killer.join(timeout=5)
    assert "index" in killed, "the worker node never started an episode"
    # Complete and in episode order: every index once, each equal to the run without Ray.
    assert report.episodes_written == EPISODES
    _assert_same(reference, _episodes(root))
    # The killed episode was started again after the kill, on the head node.
    restarts = [m.name for m in started.iterdir() if m.name.startswith(f"{killed['index']}-")]
    assert len(restarts) == 2, restarts
    assert not ray.is_initialized()  # the generator disconnected the connection it made
    add_node(cluster)  # for any later test of the module


# ------------------------------------------------ the other generators, by their command lines
REPO = Path(__file__).resolve().parents[2]


def _cli(script: str, *args: str) -> None:
    """Run `juicer-<script>` in a fresh process (the cluster's loopback setting reaches it by env)."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    command = [sys.executable, "-m", f"lerobot_juicer.scripts.juicer_{script}", *args]
    run = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]


def _same_with_and_without_ray(cluster, tmp_path, script: str, repo_id: str, args: list[str]) -> None:
    for name, extra in (("local", []), ("ray", [f"--ray.address={cluster.address}"])):
        _cli(script, *args, f"--dataset.repo_id={repo_id}", f"--dataset.root={tmp_path / name}", *extra)
    local, on_ray = _episodes(tmp_path / "local", repo_id), _episodes(tmp_path / "ray", repo_id)
    assert len(local) == 2
    _assert_same(local, on_ray)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_juicer_augment_on_the_cluster_writes_what_it_writes_locally(cluster, annotated_peg_demos, tmp_path):
    args = [f"--input.root={annotated_peg_demos}", "--dataset.num_episodes=2", "--seed=3", "--max_attempts=1"]
    args += ["--keep_failures=true"]
    _same_with_and_without_ray(cluster, tmp_path, "augment", "local/augmented", args)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_juicer_harvest_on_the_cluster_writes_what_it_writes_locally(cluster, tmp_path):
    from lerobot_juicer.testing.policies import save_tiny_diffusion_policy

    save_tiny_diffusion_policy(tmp_path / "policy", ENV)
    args = [f"--policy.path={tmp_path / 'policy'}", "--env.task=peg_in_hole", "--env.robot=so100"]
    args += ["--env.obs_type=state", "--env.episode_seconds=1.0", "--batch_size=1"]
    args += ["--dataset.num_episodes=2", "--seed=5", "--keep_failures=true"]
    _same_with_and_without_ray(cluster, tmp_path, "harvest", "local/rollouts", args)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_juicer_explore_on_the_cluster_writes_what_it_writes_locally(cluster, tmp_path):
    args = ["--env.task=balance", "--env.robot=panda", "--env.obs_type=state", "--dataset.num_episodes=2"]
    args += ["--max_attempts=1", "--keep_failures=true", "--seed=2"]
    _same_with_and_without_ray(cluster, tmp_path, "explore", "local/explored", args)
