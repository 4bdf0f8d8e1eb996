"""The Hub push: LeRobot's own `push_to_hub`, retried, never touching the local data when the network fails."""

from __future__ import annotations

import logging
import time
from pathlib import Path

logger = logging.getLogger(__name__)


def push_dataset(
    root: Path, repo_id: str, private: bool, card: str, retries: int = 3, backoff_s: float = 5.0
) -> bool:
    """Push with LeRobot's own `push_to_hub`, our card as its description; retry, then report and keep local."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root)
    for attempt in range(1, retries + 1):
        try:
            dataset.push_to_hub(private=private, tags=["lerobot-juicer"], dataset_description=card)
            logger.info("pushed %s to the Hub", repo_id)
            return True
        except Exception as e:  # network, auth, rate limits: all retried the same way
            logger.warning("push to %s failed (attempt %d/%d): %s", repo_id, attempt, retries, e)
            if attempt < retries:
                time.sleep(backoff_s * 2 ** (attempt - 1))
    logger.error(
        "could not push %s; the dataset is complete and kept at %s — push it later with "
        "`hf upload %s %s --repo-type=dataset`",
        repo_id,
        root,
        repo_id,
        root,
    )
    return False
