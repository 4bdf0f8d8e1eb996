"""A small scripted peg-in-hole demonstration dataset, made once per test session."""

import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def peg_demos(tmp_path_factory) -> Path:
    """Two successful scripted SO-100 peg-in-hole episodes (48 px cameras), not annotated."""
    from lerobot_juicer.scripts.juicer_quickstart import QuickstartConfig, run

    out = tmp_path_factory.mktemp("peg_demos")
    run(QuickstartConfig(num_episodes=2, image_size=48, output_dir=out, seed=0, repo_id="local/peg_demos"))
    return out / "dataset"


@pytest.fixture
def annotated_peg_demos(peg_demos, tmp_path) -> Path:
    """A private copy of the demos with automatic bottleneck annotations."""
    from lerobot_juicer.datagen.annotation.flags import load_dataset, propose_bottlenecks, write_bottlenecks
    from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset

    root = tmp_path / "demos"
    shutil.copytree(peg_demos, root)
    dataset = load_dataset("local/peg_demos", root)
    write_bottlenecks(dataset, propose_bottlenecks(dataset, env_from_dataset(root, obs_type="state")))
    return root
