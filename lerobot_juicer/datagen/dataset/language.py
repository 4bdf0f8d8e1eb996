"""Sub-task labels in LeRobot's language columns, written the way `lerobot-annotate` writes them.

Each label becomes a `language_persistent` row of style `subtask` stamped with the timestamp of the
frame where it starts (active until the next one, as LeRobot's renderers read persistent rows). The
rows go through LeRobot's own annotation pipeline pieces: staged per episode (`EpisodeStaging`),
checked (`StagingValidator`), written into the parquet shards (`LanguageColumnsWriter`, which also adds
an empty `language_events` column) and advertised in `meta/info.json` as the annotate executor does.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

SUBTASK_STYLE = "subtask"


def write_subtask_labels(root: Path, labels: Mapping[int, Sequence[tuple[int, str]]]) -> int:
    """Give each episode of the dataset at `root` one subtask row per `(start frame, text)` in
    `labels[episode_index]` (in order; an episode without labels gets none); returns the rows written.

    Raises:
        ValueError: a start frame outside its episode, or rows LeRobot's validator refuses.
    """
    from lerobot.annotations.steerable_pipeline.executor import Executor
    from lerobot.annotations.steerable_pipeline.reader import iter_episodes
    from lerobot.annotations.steerable_pipeline.staging import EpisodeStaging
    from lerobot.annotations.steerable_pipeline.validator import StagingValidator
    from lerobot.annotations.steerable_pipeline.writer import LanguageColumnsWriter

    root = Path(root)
    records = list(iter_episodes(root))
    written = 0
    with tempfile.TemporaryDirectory(prefix="subtask-staging-") as tmp:
        staging_dir = Path(tmp)
        for record in records:
            rows = []
            for start, text in labels.get(record.episode_index, ()):
                if not 0 <= start < record.row_count:
                    raise ValueError(
                        f"episode {record.episode_index}: label {text!r} starts at frame {start}, "
                        f"outside its {record.row_count} frames"
                    )
                rows.append(
                    {
                        "role": "assistant",
                        "content": text,
                        "style": SUBTASK_STYLE,
                        "timestamp": float(record.frame_timestamps[start]),
                        "tool_calls": None,
                    }
                )
            EpisodeStaging(staging_dir, record.episode_index).write("plan", rows)
            written += len(rows)
        report = StagingValidator().validate(records, staging_dir)
        if not report.ok:
            raise ValueError(f"sub-task labels refused by LeRobot's validator: {report.summary()}")
        LanguageColumnsWriter().write_all(records, staging_dir, root)
    with contextlib.redirect_stdout(io.StringIO()):  # it reports what it added on stdout
        Executor._ensure_annotation_metadata_in_info(root)
    return written
