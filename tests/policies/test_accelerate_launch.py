"""The README's `accelerate launch` recipe: `lerobot-train --policy.type=juicer_dp` as two CPU processes
(torch.distributed, gloo), a complete checkpoint written once by the main process."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from lerobot.configs import PreTrainedConfig

pytestmark = pytest.mark.slow  # two full `lerobot-train` processes


@pytest.mark.timeout(900)
def test_accelerate_launch_trains_juicer_dp_in_two_cpu_processes(
    tmp_path, tiny_dataset, tiny_clip_dir, train_command
):
    root, repo_id = tiny_dataset
    accelerate = shutil.which("accelerate", path=str(Path(sys.executable).parent))
    assert accelerate, "accelerate comes with lerobot[training]"
    train = train_command(root, repo_id, tiny_clip_dir, tmp_path / "run", 2)
    command = [
        accelerate,
        "launch",
        # torchrun starts the processes; `--policy.device=cpu` makes LeRobot's Accelerator a gloo
        # MULTI_CPU group (accelerate's own `--cpu` flag would run a single process).
        "--multi_gpu",
        "--num_processes=2",
        "--num_machines=1",
        "--mixed_precision=no",
        "--dynamo_backend=no",
        *train,
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=840)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log[-6000:]
    lines = [line for line in log.splitlines() if "Effective batch size" in line or "process" in line.lower()]
    assert any("Effective batch size: 4 x 2 = 8" in line for line in lines), lines[-20:]
    checkpoint = tmp_path / "run" / "checkpoints" / "000002" / "pretrained_model"
    assert PreTrainedConfig.from_pretrained(checkpoint).type == "juicer_dp"
    assert (checkpoint / "model.safetensors").stat().st_size > 0
