"""What `juicer-annotate` does: open a simulation-recorded dataset (attaching a juicer_sim state log to
a `lerobot-record` dataset first, `--states=…`), propose and save bottleneck marks (`--auto=true`), or
serve the review page (`web.py`)."""

from __future__ import annotations

import errno
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_juicer.datagen.annotation.flags import (
    load_dataset,
    propose_bottlenecks,
    read_bottlenecks,
    require_sim_state,
    write_bottlenecks,
)
from lerobot_juicer.datagen.dataset.config import DatasetRef
from lerobot_juicer.errors import UserError

logger = logging.getLogger(__name__)


@dataclass
class AnnotateConfig:
    # The dataset to annotate (its `bottleneck` column is written in place).
    dataset: DatasetRef = field(default_factory=lambda: DatasetRef(repo_id="local/juicer_demos"))
    # Propose bottlenecks from the recorded simulation and save them, instead of serving the page.
    auto: bool = False
    # With --auto: drop the existing marks instead of adding the proposals to them.
    replace: bool = False
    # Address of the page. It has no login: keep it on 127.0.0.1 unless the network is trusted.
    host: str = "127.0.0.1"
    # Port of the page (0: any free one).
    port: int = 8765
    # Episode the page opens on.
    episode: int = 0
    # The `--robot.state_log` file of the `lerobot-record --robot.type=juicer_sim` session that recorded
    # the dataset: attached first as its `sim_state` column and `meta/juicer_env.json`.
    states: Path | None = None


class AnnotateError(UserError):
    """A problem the user can fix; `main` prints it (with the next step) and exits non-zero."""


def open_dataset(cfg: AnnotateConfig):
    """The dataset to annotate, after the checks that give a useful message instead of a traceback."""
    try:
        root, repo_id = cfg.dataset.resolve("dataset")
    except ValueError as e:
        raise AnnotateError(str(e)) from e
    info_path = root / "meta" / "info.json"
    # Read before LeRobot loads it, which fails obscurely on an empty dataset.
    if json.loads(info_path.read_text()).get("total_episodes", 0) == 0:
        raise AnnotateError(f"dataset {root} has no episodes: record some first (juicer-demos)")
    dataset = load_dataset(repo_id, root)
    try:
        if cfg.states is not None:
            from lerobot_juicer.datagen.dataset.sim_states import attach_sim_states

            dataset = attach_sim_states(dataset, cfg.states)
        require_sim_state(dataset)
    except ValueError as e:
        raise AnnotateError(str(e)) from e
    if not 0 <= cfg.episode < dataset.num_episodes:
        raise AnnotateError(
            f"--episode={cfg.episode}: the dataset has episodes 0..{dataset.num_episodes - 1}"
        )
    return dataset


def propose(dataset) -> dict[int, list[int]]:
    """Automatic proposals; builds the simulation the dataset was recorded in (seconds), so call it late."""
    from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset

    # Proposals only reset states and read poses: no cameras, so no renderer is created.
    env = env_from_dataset(dataset.root, obs_type="state")
    try:
        return propose_bottlenecks(dataset, env)
    finally:
        env.close()


def run_auto(cfg: AnnotateConfig, dataset) -> dict[int, list[int]]:
    """Propose and save; existing (e.g. hand-made) marks are kept unless --replace=true."""
    try:
        proposals = propose(dataset)
    except (FileNotFoundError, ValueError) as e:  # no env sidecar, or a malformed one
        raise AnnotateError(f"cannot rebuild the simulation this dataset was recorded in: {e}") from e
    existing = {} if cfg.replace else read_bottlenecks(dataset)
    marks = {
        ep: sorted(set(existing.get(ep, [])) | set(proposals.get(ep, [])))
        for ep in sorted(set(existing) | set(proposals))
    }
    saved = read_bottlenecks(write_bottlenecks(dataset, marks))
    logger.info(
        "saved %d bottleneck marks (%d proposed) in %d episodes of %s",
        sum(map(len, saved.values())),
        sum(map(len, proposals.values())),
        len(saved),
        dataset.root,
    )
    return saved


def serve(cfg: AnnotateConfig, dataset) -> None:
    from lerobot_juicer.datagen.annotation.web import AnnotateServer, AnnotationSession

    session = AnnotationSession(dataset, propose)
    try:
        server = AnnotateServer(session, cfg.host, cfg.port)
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise AnnotateError(f"port {cfg.port} is in use: pass another one with --port=…") from e
        raise AnnotateError(f"cannot serve on {cfg.host}:{cfg.port}: {e}") from e
    if cfg.host not in ("127.0.0.1", "localhost", "::1"):
        logger.warning("serving on %s: anyone who can reach it can edit the dataset's marks", cfg.host)
    logger.info("annotating %s: open %s?episode=%d (Ctrl+C to stop)", dataset.root, server.url, cfg.episode)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        logger.info("stopped; marks that were not saved with `s` are lost")
    finally:
        server.server_close()


def annotate(cfg: AnnotateConfig) -> None:
    dataset = open_dataset(cfg)
    if cfg.auto:
        run_auto(cfg, dataset)
    else:
        serve(cfg, dataset)
