"""The Hub push: LeRobot's own `push_to_hub`, retried, never touching the local data when the network fails.

LeRobot loads a Hub dataset at the git tag of its codebase version (`v3.0`), so a push is complete only
with that tag: `push_to_hub` creates it, and so does the command printed when a push fails.

    python -m lerobot_juicer.datagen.dataset.hub me/demos path/to/dataset [--private]
"""

from __future__ import annotations

import argparse
import logging
import shlex
import time
from collections.abc import Sequence
from pathlib import Path

from lerobot_juicer.datagen.dataset.card import CARD_FILE

logger = logging.getLogger(__name__)

PUSH_MODULE = "lerobot_juicer.datagen.dataset.hub"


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
    commands = push_later_commands(root, repo_id, private)
    logger.error(
        "could not push %s; the dataset is complete and kept at %s — push it later with `%s` "
        "(LeRobot's own push: files, card and the %s tag), or with the Hub CLI: `%s`",
        repo_id,
        root,
        commands["lerobot"],
        commands["tag"],
        commands["hf"],
    )
    return False


def push_later_commands(root: Path, repo_id: str, private: bool) -> dict[str, str]:
    """Shell commands that publish the dataset at `root` so that `LeRobotDataset(repo_id)` loads it:
    `lerobot` through this module (LeRobot's push), `hf` with the Hub CLI (upload, then the tag)."""
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION

    repo, path = shlex.quote(repo_id), shlex.quote(str(root))
    private_flag = " --private" if private else ""
    return {
        "lerobot": f"python -m {PUSH_MODULE} {repo} {path}{private_flag}",
        "tag": CODEBASE_VERSION,
        "hf": (
            f"hf upload {repo} {path} . --repo-type dataset{private_flag} && "
            f"hf repos tag create {repo} {CODEBASE_VERSION} --repo-type dataset"
        ),
    }


def main(argv: Sequence[str] | None = None) -> bool:
    """Push a generated dataset folder with LeRobot's own push, its card as the description."""
    parser = argparse.ArgumentParser(prog=f"python -m {PUSH_MODULE}", description=main.__doc__)
    parser.add_argument("repo_id", help="Hub dataset repo id (user/name)")
    parser.add_argument("root", type=Path, help="the local dataset folder (with meta/info.json)")
    parser.add_argument("--private", action="store_true", help="create the Hub repo as private")
    parser.add_argument("--retries", type=int, default=3)
    args = parser.parse_args(argv)
    if not (args.root / "meta" / "info.json").is_file():
        parser.error(f"no LeRobot dataset at {args.root} (meta/info.json is missing)")
    card_path = args.root / CARD_FILE
    card = card_path.read_text() if card_path.is_file() else ""
    return push_dataset(args.root, args.repo_id, private=args.private, card=card, retries=args.retries)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    raise SystemExit(0 if main() else 1)
