"""Nothing lost by a mistake: `--overwrite` swaps in a complete dataset, `--resume` checks the work
folder's fingerprint, and a lock refuses a second run on the same root. All through the real runner."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.dataset.lock import FolderLockedError
from lerobot_juicer.datagen.dataset.writer import FingerprintMismatchError, WorkDir
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.testing.doubles import HoldPoseFactory

SIZE = 32
STEPS = 4  # expert steps per episode; the recorder adds 5 settle frames


@dataclass(frozen=True)
class CrashesAt:
    """The pose-holding expert's episodes until episode `index`, which raises once the part of the
    episode before it is on disk: a run that dies with one completed episode."""

    index: int
    parts: Path
    inner: ExpertProducer = field(default_factory=lambda: ExpertProducer(HoldPoseFactory(STEPS)))

    def __call__(self, env, seed: int, index: int):
        if index == self.index:
            deadline = time.time() + 300
            while not (self.parts / f"ep-{index - 1:06d}" / "part.json").exists() and time.time() < deadline:
                time.sleep(0.1)
            raise RuntimeError("simulated crash")
        return self.inner(env, seed=seed, index=index)


def _config(root: Path, num_episodes: int = 2, seed: int = 0, size: int = SIZE, **flags):
    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", observation_height=size, observation_width=size)
    dataset = DatasetConfig(repo_id="test/safety", root=root, num_episodes=num_episodes)
    return GenerationConfig(dataset=dataset, seed=seed, keep_failures=True, **flags), env_cfg


def _generate(gen, env_cfg, source=None):
    return generate(
        gen,
        env_cfg.sim_kwargs(),
        env_cfg.dataset_features(),
        env_cfg.fps,
        "so100_follower",
        source or ExpertProducer(HoldPoseFactory(STEPS)),
        generator="test",
    )


def _listing(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_size for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> Path:
    """The work folder of a 2-episode run (seed 0) that died after its first episode."""
    root = tmp_path_factory.mktemp("interrupted") / "ds"
    gen, env_cfg = _config(root)
    with pytest.raises(RuntimeError, match="simulated crash"):
        _generate(gen, env_cfg, CrashesAt(1, WorkDir(root).parts))
    work = WorkDir(root)
    assert sorted(p.name for p in work.parts.glob("ep-*")) == ["ep-000000"]
    return work.path


def _copy_interrupted(interrupted: Path, tmp_path: Path) -> Path:
    root = tmp_path / "ds"
    shutil.copytree(interrupted, WorkDir(root).path)
    return root


def test_overwrite_keeps_the_old_dataset_until_the_new_one_is_complete(tmp_path):
    root = tmp_path / "ds"
    _generate(*_config(root, num_episodes=1))
    old = _listing(root)

    gen, env_cfg = _config(root, num_episodes=2, overwrite=True)
    with pytest.raises(RuntimeError, match="simulated crash"):
        _generate(gen, env_cfg, CrashesAt(1, WorkDir(root).parts))
    assert _listing(root) == old  # untouched by the run that failed
    assert LeRobotDataset("test/safety", root=root).num_episodes == 1

    _generate(gen, env_cfg)
    assert LeRobotDataset("test/safety", root=root).num_episodes == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # no work folder, nothing set aside


def test_a_replace_cut_between_its_renames_puts_the_old_dataset_back(tmp_path):
    root = tmp_path / "ds"
    work = WorkDir(root)
    root.mkdir()
    (root / "data.txt").write_text("the old dataset")
    os.replace(root, work.replaced)  # the first rename of `install` happened, the second did not
    with work.locked(), pytest.raises(FileExistsError, match="--overwrite=true"):
        work.prepare(resume=True, overwrite=False)
    assert (root / "data.txt").read_text() == "the old dataset"
    assert not work.replaced.exists()


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"seed": 1}, "seed"),
        ({"size": 48}, "env.image_size"),
        ({"num_episodes": 3}, "dataset.num_episodes"),
    ],
)
def test_resume_refuses_a_work_folder_started_with_another_config(interrupted, tmp_path, change, named):
    root = _copy_interrupted(interrupted, tmp_path)
    with pytest.raises(FingerprintMismatchError) as error:
        _generate(*_config(root, resume=True, **change))
    message = str(error.value)
    assert "\n" not in message
    assert named in message.split("differs: ")[1]
    assert "--resume=false" in message and "--dataset.root" in message and "--overwrite=true" in message
    assert (WorkDir(root).part_dir(0) / "part.json").exists()  # the completed episode is kept


def test_overwrite_discards_a_work_folder_started_with_another_config(interrupted, tmp_path):
    root = _copy_interrupted(interrupted, tmp_path)
    report = _generate(*_config(root, seed=1, resume=True, overwrite=True))
    assert report.frames == 2 * (STEPS + 5)  # both episodes made in this run: the old one was dropped
    assert LeRobotDataset("test/safety", root=root).num_episodes == 2


def test_resume_refuses_a_work_folder_written_by_other_code(interrupted, tmp_path):
    root = _copy_interrupted(interrupted, tmp_path)
    fingerprint_file = WorkDir(root).fingerprint_file
    recorded = json.loads(fingerprint_file.read_text())
    recorded["code_version"]["lerobot_juicer"] = "0.0.0-other"
    fingerprint_file.write_text(json.dumps(recorded))
    with pytest.raises(FingerprintMismatchError, match=r"differs: code_version\.lerobot_juicer\)"):
        _generate(*_config(root, resume=True))


def test_resume_with_the_same_config_keeps_the_completed_episode(interrupted, tmp_path):
    root = _copy_interrupted(interrupted, tmp_path)
    report = _generate(*_config(root, resume=True))
    assert report.episodes_written == 2 and report.frames == STEPS + 5  # episode 0 kept, not redone
    assert LeRobotDataset("test/safety", root=root).num_episodes == 2


SLOW_RUN = textwrap.dedent(f"""
    import sys
    from pathlib import Path
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
    from lerobot_juicer.testing.doubles import HoldPoseFactory
    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", observation_height={SIZE}, observation_width={SIZE})
    gen = GenerationConfig(dataset=DatasetConfig(repo_id="test/safety", root=Path(sys.argv[1]), num_episodes=50))
    if __name__ == "__main__":
        generate(gen, env_cfg.sim_kwargs(), env_cfg.dataset_features(), 30, "so100_follower",
                 ExpertProducer(HoldPoseFactory(steps=100, sleep_s=0.5)), generator="test")
""")


def test_a_second_run_on_the_same_root_is_refused_naming_the_lock_and_its_pid(tmp_path):
    script = tmp_path / "slow_run.py"
    script.write_text(SLOW_RUN)
    root = tmp_path / "ds"
    lock = WorkDir(root).path / "LOCK"
    first = subprocess.Popen([sys.executable, str(script), str(root)])
    try:
        deadline = time.time() + 300
        started = WorkDir(root).fingerprint_file  # written under the lock, once the work folder is ready
        while time.time() < deadline and not (
            started.exists() and lock.read_text().strip() == str(first.pid)
        ):
            assert first.poll() is None, "the first run ended early"
            time.sleep(0.2)
        with pytest.raises(FolderLockedError) as error:
            _generate(*_config(root, num_episodes=1, overwrite=True))
        message = str(error.value)
        assert str(lock) in message and f"pid {first.pid}" in message and "\n" not in message
        # The refused run (an overwrite) left the first run's work folder as it was.
        assert lock.read_text().strip() == str(first.pid) and WorkDir(root).fingerprint_file.exists()
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()


def test_a_lock_left_by_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.Popen(["true"])
    dead.wait()
    root = tmp_path / "ds"
    lock = WorkDir(root).path / "LOCK"
    lock.parent.mkdir()
    lock.write_text(f"{dead.pid}\n")
    report = _generate(*_config(root, num_episodes=1))
    assert report.episodes_written == 1
    assert not lock.parent.exists()  # released and removed with the work folder
