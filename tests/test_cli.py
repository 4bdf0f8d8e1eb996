"""The `juicer-*` commands: LeRobot-shaped flags, old spellings refused with the new one, and bad values
ended with one line naming the choices, never a traceback."""

import os
import subprocess
import sys
from pathlib import Path

import draccus
import pytest

from lerobot_juicer.datagen.demos import DemosConfig
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, renamed_flag

BIN = Path(sys.executable).parent


def _run(command: str, *flags: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    return subprocess.run([str(BIN / command), *flags], capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.parametrize(
    ("command", "flag", "expected"),
    [
        (
            "juicer-pipeline",
            "--env.task=nope",
            "unknown task 'nope'; choose one of: one_leg, lamp, peg_in_hole",
        ),
        ("juicer-pipeline", "--preset=huge", "unknown preset 'huge'; choose one of: quick, paper"),
        (
            "juicer-demos",
            "--dataset.num_episodes=-3",
            "--dataset.num_episodes must be a positive integer, got -3",
        ),
        ("juicer-demos", "--dataset.rgb_encoder.vcodec=xvid", "Invalid vcodec 'xvid'"),
        (
            "juicer-augment",
            "--input.root=/no/such/folder",
            "no LeRobot dataset at --input.root=/no/such/folder",
        ),
        ("juicer-demos", "--repo_id=me/demos", "--repo_id is now --dataset.repo_id"),
        ("juicer-augment", "--source=data/demos", "--source is now --input.repo_id"),
        ("juicer-pipeline", "--task=one_leg", "--task is now --env.task"),
        ("juicer-annotate", "--root=data/demos", "--root is now --dataset.root"),
    ],
)
def test_bad_input_ends_with_one_line_not_a_traceback(command, flag, expected):
    result = _run(command, flag)
    assert result.returncode != 0
    assert "Traceback" not in result.stderr, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{command}: ") and expected in last, result.stderr


def test_renamed_flags_keep_their_sub_fields():
    assert renamed_flag(["--rgb_encoder.crf=30"], DATASET_RENAMES) == (
        "--rgb_encoder.crf is now --dataset.rgb_encoder.crf"
    )
    assert renamed_flag(["--dataset.root=x", "--seed=1"], DATASET_RENAMES) is None


def test_generator_flags_nest_under_dataset_as_in_lerobot_record():
    cfg = draccus.parse(
        DemosConfig,
        args=["--env.task=one_leg", "--dataset.num_episodes=3", "--dataset.rgb_encoder.vcodec=h264"],
    )
    assert (cfg.env.task, cfg.dataset.num_episodes, cfg.dataset.rgb_encoder.vcodec) == ("one_leg", 3, "h264")
