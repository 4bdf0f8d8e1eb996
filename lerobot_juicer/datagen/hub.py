"""Dataset cards and the Hub push: what was generated, how, and how well — and a push that retries and
never touches the local data when the network fails."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lerobot_juicer.datagen.runner import GenerationReport

logger = logging.getLogger(__name__)

CARD_FILE = "README.md"


def card_markdown(generator: str, report: GenerationReport, config: dict[str, Any]) -> str:
    env = config.get("env", {})
    rows = [
        ("generator", generator),
        ("task", env.get("task", "?")),
        ("robot", env.get("robot", "?")),
        ("episodes written", report.episodes_written),
        ("episodes failed (all attempts)", report.episodes_failed),
        ("attempts", report.attempts),
        ("success rate (per attempt)", f"{100 * report.success_rate:.1f} %"),
        ("frames generated this run", report.frames),
        ("frames/s (this run, all workers)", f"{report.frames_per_s:.1f}"),
        ("seeds", f"episode i tried with seed {config['generation']['seed']} + i (+ 100003 per retry)"),
    ]
    lines = [f"# {generator} dataset", "", "Generated with lerobot-juicer.", "", "| | |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in rows]
    if report.failure_reasons:
        lines += ["", "## Rejections and failures", "", "| reason | count |", "|---|---|"]
        lines += [f"| {r} | {n} |" for r, n in sorted(report.failure_reasons.items(), key=lambda kv: -kv[1])]
    lines += ["", "## Configuration", "", "```json", json.dumps(config, indent=2, default=str), "```", ""]
    return "\n".join(lines)


def write_card(root: Path, generator: str, report: GenerationReport, config: dict[str, Any]) -> str:
    text = card_markdown(generator, report, config)
    (Path(root) / CARD_FILE).write_text(text)
    return text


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
