"""The shared writer and runner: schema, re-rendering from sim_state, shards, resume, refusals."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.testing.doubles import HoldPoseFactory
from tests.processes import is_running

SIZE = 32


def _setup(tmp_path, **gen_kwargs):
    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole", robot="so100", observation_height=SIZE, observation_width=SIZE
    )
    kwargs = env_cfg.sim_kwargs()
    dataset = DatasetConfig(
        repo_id="test/demos", root=tmp_path / "ds", num_episodes=gen_kwargs.pop("num_episodes", 10)
    )
    gen = GenerationConfig(dataset=dataset, keep_failures=True, **gen_kwargs)
    return gen, env_cfg, kwargs


def _generate(gen, env_cfg, kwargs, steps=8):
    return generate(
        gen,
        kwargs,
        env_cfg.dataset_features(),
        env_cfg.fps,
        "so100_follower",
        ExpertProducer(HoldPoseFactory(steps)),
        generator="test",
    )


def test_two_episodes_load_in_stock_lerobot_and_sim_state_rerenders_the_frame(tmp_path):
    gen, env_cfg, kwargs = _setup(tmp_path, num_episodes=2)
    report = _generate(gen, env_cfg, kwargs)
    assert report.episodes_written == 2 and report.attempts == 2
    ds = LeRobotDataset("test/demos", root=tmp_path / "ds")
    assert ds.num_episodes == 2 and ds.num_frames == 2 * (8 + 5)  # 8 expert steps + 5 settle frames
    assert set(env_cfg.dataset_features()) <= set(ds.features)
    assert {"source", "source_episode", "source_frame", "sim_state"} <= set(ds.features)
    frame = ds[3]
    assert frame["task"] == "pick up the square peg and insert it into the hole"
    assert frame["source"] == "scripted"

    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(**kwargs)
    env.reset(seed=0)
    image = env.render_state(frame["sim_state"].numpy().astype(np.float64))["front"]
    stored = (frame["observation.images.front"].permute(1, 2, 0).numpy() * 255).round()
    # Videos are lossy (AV1 by default): the re-render matches the decoded frame up to compression noise.
    assert np.abs(image.astype(float) - stored).mean() < 4.0
    other = env.render_state(ds[20]["sim_state"].numpy().astype(np.float64))["front"]  # episode 1: other seed
    assert np.abs(image.astype(float) - other).mean() > 0.3
    card = (tmp_path / "ds" / "README.md").read_text()
    assert "success rate" in card and "peg_in_hole" in card
    assert not (tmp_path / "ds.work").exists()
    # Every camera frame reached its video: the streaming encoder drops frames when its queue fills.
    for key in ds.meta.video_keys:
        videos = sorted((tmp_path / "ds" / "videos" / key).rglob("*.mp4"))
        assert sum(_decoded_frames(v) for v in videos) == ds.num_frames, key


def test_generation_keeps_the_terminal_for_its_own_progress_bar(tmp_path):
    """The encoder banners and per-step bars of the libraries underneath would bury the generator's bar.

    In a fresh process, as the generator commands run: `datasets` reads its setting when first imported.
    The source re-enables the bars before every episode, as LeRobot does whenever it loads a dataset.
    """
    script = tmp_path / "gen.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import lerobot_juicer.datagen  # noqa: F401  (first, as in the generator commands)
            import datasets
            from pathlib import Path
            from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
            from lerobot_juicer.datagen.dataset.generate import generate
            from lerobot_juicer.datagen.recording.producers import ExpertProducer
            from lerobot_juicer.testing.doubles import HoldPoseFactory
            from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

            inner = ExpertProducer(HoldPoseFactory(8))

            def source(env, seed, index):
                datasets.enable_progress_bars()
                return inner(env, seed=seed, index=index)

            cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", observation_height={SIZE}, observation_width={SIZE})
            kwargs = cfg.sim_kwargs()
            gen = GenerationConfig(dataset=DatasetConfig(repo_id="test/demos", root=Path({str(tmp_path / "ds")!r}), num_episodes=2))
            if __name__ == "__main__":  # the writer runs in a spawned process, which re-imports this file
                features = cfg.dataset_features()
                generate(gen, kwargs, features, cfg.fps, "so100_follower", source, generator="test")
            """
        )
    )
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    for noise in ("Svt[info]", "Map:", "Copy data and videos"):
        assert noise not in run.stderr, noise
    assert "test: " in run.stderr and "2/2" in run.stderr  # the generator's own bar is still there


def _decoded_frames(path) -> int:
    import av

    with av.open(str(path)) as container:
        return sum(1 for _ in container.decode(video=0))


def test_sim_state_resets_exactly(tmp_path):
    gen, env_cfg, kwargs = _setup(tmp_path, num_episodes=1)
    _generate(gen, env_cfg, kwargs)
    ds = LeRobotDataset("test/demos", root=tmp_path / "ds")
    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(**{**kwargs, "obs_type": "state"})
    env.reset(seed=5)
    state = ds[4]["sim_state"].numpy()
    env.set_state(state)
    np.testing.assert_array_equal(env.get_state(), state)
    np.testing.assert_allclose(env.joint_positions(), ds[4]["observation.state"].numpy(), atol=1e-4)


@pytest.mark.slow
def test_two_workers_write_two_shards_merged_into_one_dataset(tmp_path):
    gen, env_cfg, kwargs = _setup(tmp_path, num_episodes=4, num_workers=2)
    report = _generate(gen, env_cfg, kwargs)
    assert report.episodes_written == 4
    ds = LeRobotDataset("test/demos", root=tmp_path / "ds")
    assert ds.num_episodes == 4
    assert sorted(ds.meta.episodes["episode_index"]) == [0, 1, 2, 3]


def test_camera_codec_is_chosen_with_lerobots_encoder_flags(tmp_path):
    from lerobot.configs.video import RGBEncoderConfig

    gen, env_cfg, kwargs = _setup(tmp_path, num_episodes=1)
    gen.dataset.rgb_encoder = RGBEncoderConfig(vcodec="h264", preset="veryfast")
    _generate(gen, env_cfg, kwargs)
    ds = LeRobotDataset("test/demos", root=tmp_path / "ds")
    for key in ds.meta.video_keys:
        assert ds.meta.features[key]["info"]["video.codec"] == "h264", ds.meta.features[key]["info"]
    assert ds[3]["observation.images.front"].shape == (3, SIZE, SIZE)
    with pytest.raises(ValueError, match="libsvtav1"):
        RGBEncoderConfig(vcodec="mpeg2")  # LeRobot's own check lists the valid codecs


def test_refuses_to_overwrite_and_rejects_bad_counts(tmp_path):
    gen, env_cfg, kwargs = _setup(tmp_path, num_episodes=1)
    _generate(gen, env_cfg, kwargs)
    with pytest.raises(FileExistsError, match="--overwrite"):
        _generate(gen, env_cfg, kwargs)
    gen.overwrite = True
    _generate(gen, env_cfg, kwargs)  # replaces it
    for bad in (0, -3):
        with pytest.raises(ValueError, match="--dataset.num_episodes must be a positive integer"):
            _setup(tmp_path / "x", num_episodes=bad)


def test_unwritable_root_fails_before_any_work(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        gen, env_cfg, kwargs = _setup(tmp_path, num_episodes=1)
        gen.dataset.root = locked / "ds"
        if os.geteuid() == 0:  # root ignores permission bits: use a path under a regular file instead
            (tmp_path / "file").write_text("")
            gen.dataset.root = tmp_path / "file" / "ds"
        with pytest.raises((PermissionError, NotADirectoryError, FileExistsError, OSError)):
            _generate(gen, env_cfg, kwargs)
    finally:
        locked.chmod(0o700)


KILLABLE = textwrap.dedent("""
    import sys
    from pathlib import Path
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.testing.doubles import HoldPoseFactory
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
    root, resume = Path(sys.argv[1]), sys.argv[2] == "resume"
    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", observation_height=32, observation_width=32)
    kwargs = env_cfg.sim_kwargs()
    gen = GenerationConfig(dataset=DatasetConfig(repo_id="test/killed", root=root, num_episodes=4), resume=resume, keep_failures=True)
    if __name__ == "__main__":
        generate(gen, kwargs, env_cfg.dataset_features(), 30, "so100_follower",
                 ExpertProducer(HoldPoseFactory(steps=10, sleep_s=0 if resume else 0.15)), generator="test")
""")


@pytest.mark.slow
def test_sigkill_then_resume_keeps_every_completed_episode(tmp_path):
    script = tmp_path / "gen.py"
    script.write_text(KILLABLE)
    root = tmp_path / "ds"
    proc = subprocess.Popen([sys.executable, str(script), str(root), "fresh"])
    parts = root.with_name("ds.work") / "parts"
    deadline = time.time() + 300
    while time.time() < deadline and len(list(parts.glob("ep-*"))) < 1:
        time.sleep(0.2)
    time.sleep(0.5)  # into the second episode: it is in flight when the kill lands
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    survivors = {p.name for p in parts.glob("ep-*")}
    assert 1 <= len(survivors) < 4
    metas = {p.parent.name: json.loads(p.read_text()) for p in parts.glob("ep-*/part.json")}
    subprocess.run([sys.executable, str(script), str(root), "resume"], check=True, timeout=600)
    ds = LeRobotDataset("test/killed", root=root)
    assert ds.num_episodes == 4 and ds.num_frames == 4 * 15
    assert sorted(ds.meta.episodes["episode_index"]) == [0, 1, 2, 3]
    assert len(metas) == len(survivors)  # every surviving part was whole (had its metadata)


ORPHAN = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from lerobot_juicer.datagen.dataset.parts import PartWriter
    from lerobot_juicer.datagen.dataset.writer import DatasetSpec, WorkDir
    import multiprocessing as mp
    if __name__ == "__main__":
        work = WorkDir(Path(sys.argv[1]))
        work.prepare(resume=False, overwrite=False)
        events = mp.get_context("spawn").Queue()
        writer = PartWriter(DatasetSpec("test/orphan", 30, {}, "so100_follower"), work, events)
        time.sleep(3)  # started and waiting for episodes
        assert writer.process.is_alive()
        print(writer.process.pid, flush=True)
        time.sleep(120)
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux's prctl")
def test_writer_process_dies_with_a_killed_generator(tmp_path):
    """An orphaned writer would go on writing parts while a `--resume` run reads the same folder."""
    script = tmp_path / "orphan.py"
    script.write_text(ORPHAN)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path / "ds")], stdout=subprocess.PIPE, text=True
    )
    writer_pid = int(proc.stdout.readline())
    assert is_running(writer_pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 60  # a loaded machine may still be starting the writer's interpreter
    while time.time() < deadline and is_running(writer_pid):
        time.sleep(0.1)
    assert not is_running(writer_pid)
