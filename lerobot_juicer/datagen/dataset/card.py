"""The dataset card (`README.md`): what was generated, how, and how well."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from lerobot_juicer.datagen.dataset.config import GenerationReport

CARD_FILE = "README.md"


def card_markdown(
    generator: str, report: GenerationReport, config: dict[str, Any], rows: dict[str, Any] | None = None
) -> str:
    """The card's text; `rows` (the generator's own figures) extend its table."""
    env = config.get("env", {})
    table = [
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
        *(rows or {}).items(),
    ]
    lines = [f"# {generator} dataset", "", "Generated with lerobot-juicer.", "", "| | |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in table]
    if report.failure_reasons:
        lines += ["", "## Rejections and failures", "", "| reason | count |", "|---|---|"]
        lines += [f"| {r} | {n} |" for r, n in sorted(report.failure_reasons.items(), key=lambda kv: -kv[1])]
    lines += ["", "## Configuration", "", "```json", json.dumps(config, indent=2, default=str), "```", ""]
    return "\n".join(lines)


def write_card(
    root: Path,
    generator: str,
    report: GenerationReport,
    config: dict[str, Any],
    rows: dict[str, Any] | None = None,
) -> str:
    text = card_markdown(generator, report, config, rows)
    (Path(root) / CARD_FILE).write_text(text)
    return text
