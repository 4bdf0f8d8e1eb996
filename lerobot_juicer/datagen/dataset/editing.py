"""Column edits of a LeRobotDataset in place, through LeRobot's own `modify_features`.

LeRobot writes an edited copy; the copy is built beside the dataset and swapped in by renames, so an
interrupted edit never leaves a half-edited dataset, and `meta/juicer_env.json` travels with it.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np


def edit_in_place(
    dataset,
    add: dict[str, tuple[np.ndarray, dict]] | None = None,
    remove: list[str] | None = None,
    suffix: str = "editing",
):
    """Remove the columns `remove`, then add `add` (name -> (one row per frame, feature info)); returns the
    dataset reloaded from its root."""
    from lerobot.datasets.dataset_tools import modify_features
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_juicer.datagen.dataset.env_sidecar import copy_env_config

    root, repo_id = Path(dataset.root), dataset.repo_id
    staging = root.with_name(f"{root.name}.{suffix}")
    stripped = root.with_name(f"{root.name}.{suffix}-stripped")
    backup = root.with_name(f"{root.name}.{suffix}-before")
    for path in (staging, stripped, backup):
        if path.exists():
            shutil.rmtree(path)
    edited = dataset
    if remove:  # LeRobot refuses to add a column that exists: drop it in a pass of its own
        edited = modify_features(edited, remove_features=list(remove), output_dir=stripped, repo_id=repo_id)
    if add:
        modify_features(edited, add_features=dict(add), output_dir=staging, repo_id=repo_id)
    else:
        stripped.rename(staging)
    copy_env_config(root, staging)
    root.rename(backup)
    staging.rename(root)
    shutil.rmtree(backup)
    if stripped.exists():
        shutil.rmtree(stripped)
    return LeRobotDataset(repo_id, root=root)
