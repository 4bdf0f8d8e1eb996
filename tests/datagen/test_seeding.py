"""A seed fixes the data: named streams per purpose, and the same episodes in the same order whatever
the worker count, and after a killed run is resumed (the real scripted expert on SO-100 peg_in_hole)."""

import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from lerobot_juicer.datagen.dataset.config import SEED_STRIDE
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.seeding import purpose_rng

DR = {"lighting": True, "colors": True, "camera_jitter": 0.01}


def test_purpose_streams_repeat_and_are_independent_of_each_other_and_of_the_layout():
    a = purpose_rng(3, "domain_randomization").random(8)
    np.testing.assert_array_equal(a, purpose_rng(3, "domain_randomization").random(8))
    assert not np.allclose(a, purpose_rng(3, "another purpose").random(8))
    assert not np.allclose(a, purpose_rng(4, "domain_randomization").random(8))
    assert not np.allclose(a, np.random.default_rng(3).random(8))  # gymnasium's layout generator
    for bad in (-1, 1.5, "3"):
        with pytest.raises(ValueError, match="non-negative integer"):
            purpose_rng(bad, "domain_randomization")


def _layout(env, seed=None):
    env.reset(seed=seed)
    return np.concatenate([np.concatenate(p) for p in env.part_poses().values()])


def _layout_in(env, state):
    env.set_state(state)
    return np.concatenate([np.concatenate(p) for p in env.part_poses().values()])


def test_domain_randomization_leaves_the_layout_of_a_seed_unchanged_and_repeats_under_it():
    plain = JuicerEnv(task="peg_in_hole", obs_type="state")
    randomized = JuicerEnv(task="peg_in_hole", obs_type="state", domain_randomization=DR)
    for seed in (0, 1, 2):
        np.testing.assert_array_equal(_layout(plain, seed), _layout(randomized, seed))
    # Unseeded resets continue both streams, still apart: the next layouts match as well.
    np.testing.assert_array_equal(_layout(plain), _layout(randomized))
    _layout(randomized, 5)
    lights = randomized.model.light_diffuse.copy()
    _layout(randomized, 6)
    assert not np.allclose(lights, randomized.model.light_diffuse)
    _layout(randomized, 5)
    np.testing.assert_array_equal(lights, randomized.model.light_diffuse)


# The killable helper of test_writer.py, running the real scripted expert on state observations. A
# fresh run pauses after each episode, so the kill lands with some parts written and others to go.
SCRIPT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate
    from lerobot_juicer.datagen.demos import ScriptedExpertFactory
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    root, workers, mode = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", robot="so100", obs_type="state")
    inner = ExpertProducer(ScriptedExpertFactory("peg_in_hole"), max_steps=env_cfg.max_episode_steps)

    def paused(env, seed, index):
        episode = inner(env, seed=seed, index=index)
        time.sleep(2.0)
        return episode

    gen = GenerationConfig(
        dataset=DatasetConfig(repo_id="test/seeded", root=root, num_episodes=int(sys.argv[4])),
        num_workers=workers, seed=11, resume=mode == "resume",
    )
    if __name__ == "__main__":
        generate(gen, env_cfg.sim_kwargs(), env_cfg.dataset_features(), env_cfg.fps, "so100_follower",
                 paused if mode == "killed" else inner, generator="test")
""")
EPISODES = 3


def _run(script, root, workers: int, mode: str = "fresh") -> None:
    cmd = [sys.executable, str(script), str(root), str(workers), mode, str(EPISODES)]
    subprocess.run(cmd, check=True, timeout=900)


def _episodes(root) -> list[dict[str, np.ndarray]]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("test/seeded", root=root)
    table = ds.hf_dataset.with_format("numpy")
    index = np.asarray(table["episode_index"])
    columns = {k: np.stack(list(table[k])) for k in ("action", "sim_state")}
    return [{k: v[index == e] for k, v in columns.items()} for e in range(ds.num_episodes)]


def _assert_same(expected, actual, what: str) -> None:
    assert len(actual) == len(expected), what
    for i, (a, b) in enumerate(zip(expected, actual, strict=True)):
        assert a["action"].shape == b["action"].shape, f"{what}: episode {i} length"
        np.testing.assert_allclose(b["action"], a["action"], atol=1e-6, err_msg=f"{what}: episode {i}")
        np.testing.assert_array_equal(b["sim_state"], a["sim_state"], err_msg=f"{what}: episode {i}")


@pytest.mark.slow
@pytest.mark.timeout(1800)  # three generator runs as subprocesses, each with its own 900 s limit
def test_same_seed_same_episodes_in_index_order_with_one_or_two_workers_and_after_a_resume(tmp_path):
    script = tmp_path / "gen.py"
    script.write_text(SCRIPT)
    _run(script, tmp_path / "one", 1)
    reference = _episodes(tmp_path / "one")
    assert len(reference) == EPISODES
    # Episode i is index i's: it starts from the layout of seed 11 + i, or of one of its retries.
    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
    for i, episode in enumerate(reference):
        starts = [_layout(env, 11 + i + k * SEED_STRIDE) for k in range(3)]  # max_attempts = 3
        assert any(np.allclose(_layout_in(env, episode["sim_state"][0]), s, atol=1e-6) for s in starts), i
    assert not np.allclose(reference[0]["action"][:50], reference[1]["action"][:50])

    _run(script, tmp_path / "two", 2)
    _assert_same(reference, _episodes(tmp_path / "two"), "two workers")

    root = tmp_path / "resumed"
    cmd = [sys.executable, str(script), str(root), "1", "killed", str(EPISODES)]
    proc = subprocess.Popen(cmd)
    parts = root.with_name("resumed.work") / "parts"
    deadline = time.time() + 600
    while time.time() < deadline and not any(parts.glob("ep-*")) and proc.poll() is None:
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 1 <= len(list(parts.glob("ep-*"))) < EPISODES
    _run(script, root, 2, "resume")  # resumed with another worker count too
    _assert_same(reference, _episodes(root), "killed and resumed")
