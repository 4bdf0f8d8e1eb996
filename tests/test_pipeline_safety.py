"""The pipeline resumes only what it started with the same config, and its LeRobot children die with it."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from lerobot_juicer.pipeline.loop import (
    STAGES,
    STATE_FILE,
    ConfigChangedError,
    PipelineConfig,
    config_record,
    run,
)
from tests.processes import is_running


def _finished_state(cfg: PipelineConfig) -> dict:
    """A state file as a completed run of `cfg` leaves it (stage results abridged)."""
    return {"_config": config_record(cfg), **{name: {"stage_seconds": 1.0} for name, _ in STAGES}}


def test_pipeline_resumes_only_on_an_identical_config(tmp_path):
    cfg = PipelineConfig(output_dir=tmp_path / "p", demos=2, train_steps=20)
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / STATE_FILE).write_text(json.dumps(_finished_state(cfg)))
    assert run(cfg) == _finished_state(cfg)  # the same config: every stage is kept, nothing reruns

    changed = PipelineConfig(output_dir=tmp_path / "p", demos=2, train_steps=30, seed=1)
    with pytest.raises(ConfigChangedError) as error:
        run(changed)
    message = str(error.value)
    assert "\n" not in message
    assert message.split("differs: ")[1].startswith("seed, sizes.train_steps, train_steps)")
    assert "--restart=true" in message and "--output_dir" in message
    assert json.loads((tmp_path / "p" / STATE_FILE).read_text()) == _finished_state(cfg)  # untouched


def test_a_state_file_from_before_full_configs_is_not_resumed(tmp_path):
    cfg = PipelineConfig(output_dir=tmp_path / "p")
    (tmp_path / "p").mkdir()
    old = {"_config": {"task": "peg_in_hole", "robot": "so100", "preset": "quick"}, "demos": {}}
    (tmp_path / "p" / STATE_FILE).write_text(json.dumps(old))
    with pytest.raises(ConfigChangedError, match=r"differs: .*env\.task.*--restart=true"):
        run(cfg)


# The pipeline's launcher runs a stand-in for lerobot-train: a child that starts a child of its own (as
# lerobot-train's data-loader workers are) and writes both pids.
PIPELINE = textwrap.dedent("""
    import sys
    from pathlib import Path
    from lerobot_juicer.processes import run_child
    out = Path(sys.argv[1])
    child = (
        "import os, subprocess, sys, time;"
        "g = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)']);"
        "open(sys.argv[1] + '.tmp', 'w').write(f'{os.getpid()} {g.pid}');"
        "os.replace(sys.argv[1] + '.tmp', sys.argv[1]);"
        "time.sleep(600)"
    )
    run_child([sys.executable, "-c", child, str(out / "pids")], out / "child.log")
""")


def _gone_within(pids: list[int], seconds: float) -> bool:
    deadline = time.time() + seconds
    while time.time() < deadline and any(is_running(p) for p in pids):
        time.sleep(0.1)
    return not any(is_running(p) for p in pids)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux's prctl")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_lerobot_children_die_with_a_killed_pipeline(tmp_path, sig):
    script = tmp_path / "pipeline.py"
    script.write_text(PIPELINE)
    pipeline = subprocess.Popen([sys.executable, str(script), str(tmp_path)])
    pids = tmp_path / "pids"
    deadline = time.time() + 120
    while time.time() < deadline and not pids.exists():
        assert pipeline.poll() is None, "the pipeline ended before its child started"
        time.sleep(0.1)
    child, grandchild = (int(p) for p in pids.read_text().split())
    try:
        assert is_running(child) and is_running(grandchild)
        pipeline.send_signal(sig)
        pipeline.wait(timeout=60)
        assert _gone_within([child], 15), "the child outlived the pipeline"
        if sig == signal.SIGTERM:  # the pipeline was still there to take down the child's process group
            assert _gone_within([grandchild], 15), "the child's own child outlived the pipeline"
    finally:
        for pid in (child, grandchild):  # after a SIGKILL only the child is killed by the OS
            if is_running(pid):
                os.kill(pid, signal.SIGKILL)
