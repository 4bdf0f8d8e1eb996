"""`juicer-annotate`: mark bottleneck frames of a simulation-recorded dataset, automatically or by hand.

    juicer-annotate --auto=true --repo_id=me/peg_demos --root=data/peg_demos   # propose and save
    juicer-annotate --repo_id=me/peg_demos --root=data/peg_demos               # review on a local page

The marks are the dataset's `bottleneck` column (see `annotation.py`), so they travel with the
dataset and can be edited again later. The page (http://127.0.0.1:8765/) shows the front and wrist
cameras, the saved marks and the automatic proposals; its keys are listed on it.
"""

from __future__ import annotations

import errno
import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lerobot_juicer.cli import parse_flags
from lerobot_juicer.datagen.annotation import (
    load_dataset,
    propose_bottlenecks,
    read_bottlenecks,
    require_sim_state,
    write_bottlenecks,
)

logger = logging.getLogger(__name__)


@dataclass
class AnnotateConfig:
    # Dataset repo id (`user/name`); also the local folder name under $HF_LEROBOT_HOME without --root.
    repo_id: str = "local/juicer_demos"
    # Local dataset folder; defaults to $HF_LEROBOT_HOME/<repo_id>.
    root: Path | None = None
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

    def dataset_root(self) -> Path:
        if self.root is not None:
            return Path(self.root)
        from lerobot.utils.constants import HF_LEROBOT_HOME

        return Path(HF_LEROBOT_HOME) / self.repo_id


class AnnotateError(Exception):
    """A problem the user can fix; `main` prints it (with the next step) and exits non-zero."""


def open_dataset(cfg: AnnotateConfig):
    """The dataset to annotate, after the checks that give a useful message instead of a traceback."""
    root = cfg.dataset_root()
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise AnnotateError(
            f"no LeRobot dataset at {root} ({info_path.relative_to(root)} is missing): pass --root=<dataset "
            "folder>, or record one first (juicer-demos --repo_id=… --root=…)"
        )
    # Read before LeRobot loads it, which fails obscurely on an empty dataset.
    if json.loads(info_path.read_text()).get("total_episodes", 0) == 0:
        raise AnnotateError(f"dataset {root} has no episodes: record some first (juicer-demos)")
    dataset = load_dataset(cfg.repo_id, root)
    try:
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
    from lerobot_juicer.datagen.writer import env_from_dataset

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
    from lerobot_juicer.datagen.annotate_web import AnnotateServer, AnnotationSession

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


def main(argv: Sequence[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cfg = parse_flags(AnnotateConfig, args=argv)
    try:
        dataset = open_dataset(cfg)
        if cfg.auto:
            run_auto(cfg, dataset)
        else:
            serve(cfg, dataset)
    except AnnotateError as e:
        raise SystemExit(f"juicer-annotate: error: {e}") from None


if __name__ == "__main__":
    main()
