"""The pipeline report shows what the pipeline recorded, even when every dataset is state-only."""

import numpy as np
from PIL import Image

from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.dataset.pictures import RENDER_SIZE
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.pipeline.report import write_report
from lerobot_juicer.testing.doubles import HoldPoseFactory


def test_report_shows_a_state_only_dataset_rendered_from_its_sim_state(tmp_path):
    root = tmp_path / "p" / "datasets" / "demos"
    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", obs_type="state")
    generate(
        GenerationConfig(
            dataset=DatasetConfig(repo_id="local/demos", root=root, num_episodes=1),
            keep_failures=True,
            max_attempts=1,
        ),
        env_cfg.generation_kwargs(),
        env_cfg.dataset_features(),
        env_cfg.fps,
        "so100_follower",
        ExpertProducer(HoldPoseFactory(8)),
        generator="test",
    )
    state = {"demos": {"episodes": 1, "success_rate": 0.0}}
    config = {"env": {"task": "peg_in_hole", "robot": "so100"}, "preset": "quick"}
    datasets = {"demos": ("local/demos", root), "augmented": ("local/augmented", tmp_path / "missing")}
    report = write_report(tmp_path / "p", state, config, {}, datasets)

    text = report.read_text()
    assert text.startswith("# JUICER pipeline: peg_in_hole on so100 (quick preset)")
    assert "![demos](demos.png)" in text and "rendered from sim_state" in text
    assert "augmented.png" not in text  # a stage that did not run shows nothing
    sheet = np.asarray(Image.open(report.parent / "demos.png"))
    # Six moments side by side, front over wrist, each a rendered scene rather than a blank.
    assert sheet.shape == (2 * RENDER_SIZE, 6 * RENDER_SIZE, 3)
    for column in np.split(sheet, 6, axis=1):
        for view in np.split(column, 2, axis=0):
            assert view.std() > 20
