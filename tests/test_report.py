"""The pipeline report shows what the pipeline recorded, even when every dataset is state-only."""

import numpy as np
from PIL import Image

from lerobot_juicer.datagen.dataset.pictures import RENDER_SIZE
from lerobot_juicer.pipeline.report import write_report
from lerobot_juicer.testing.doubles import record_holding_episodes


def test_report_shows_a_state_only_dataset_rendered_from_its_sim_state(tmp_path):
    root = tmp_path / "p" / "datasets" / "demos"
    record_holding_episodes(root, "local/demos", steps=8, obs_type="state")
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


def test_a_screwed_task_says_so_in_the_title(tmp_path):
    config = {"env": {"task": "one_leg", "robot": "koch", "screw": True}, "preset": "paper"}
    (tmp_path / "p").mkdir()
    report = write_report(tmp_path / "p", {}, config, {}, {})
    assert report.read_text().startswith("# JUICER pipeline: one_leg (screwed) on koch (paper preset)")
