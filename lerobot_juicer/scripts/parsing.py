"""What every `juicer-*` command shares around LeRobot's `parser.wrap`: logging set up once, flags that
were renamed refused with their new spelling, and bad input ended with one line instead of a traceback."""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import draccus

from lerobot_juicer.errors import UserError

# Flags every generator spelled flat before they moved under `--dataset.*` (as in `lerobot-record`).
DATASET_RENAMES = {
    "repo_id": "dataset.repo_id",
    "root": "dataset.root",
    "num_episodes": "dataset.num_episodes",
    "push_to_hub": "dataset.push_to_hub",
    "private": "dataset.private",
    "rgb_encoder": "dataset.rgb_encoder",
}
# Errors whose message is the whole story; anything else is a bug and keeps its traceback.
USER_ERRORS = (UserError, ValueError, FileNotFoundError)


def setup_logging() -> None:
    """One format for every command; LeRobot's dataset chatter (aggregation, loading) kept quiet."""
    # force: importing LeRobot logs through the root logger (lerobot.utils.import_utils), which installs a
    # WARNING-level handler, so a plain basicConfig would be a no-op and every INFO line lost.
    logging.basicConfig(level=logging.INFO, format="%(message)s", force=True)
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's import notes, at every render setup


def renamed_flag(args: Sequence[str], renames: Mapping[str, str]) -> str | None:
    """The message for the first flag of `args` spelled the old way (`--root` for `--dataset.root`), if any."""
    for arg in args:
        if not arg.startswith("--"):
            continue
        name = arg[2:].split("=", 1)[0]
        head, _, rest = name.partition(".")
        if head in renames:
            new = renames[head] + (f".{rest}" if rest else "")
            return f"--{name} is now --{new}"
    return None


def _root_cause(error: BaseException) -> BaseException:
    while error.__cause__ is not None:
        error = error.__cause__
    return error


def run_command(main: Callable[[], Any], renames: Mapping[str, str] | None = None) -> Any:
    """Run a `@parser.wrap()` function on `sys.argv`, ending bad input with one line naming the command.

    draccus wraps what a config raises (an unknown task, with the valid ones listed) in "Couldn't
    instantiate class …", which says nothing a user can act on; the config's own message is shown instead.
    """
    prog = os.path.basename(sys.argv[0]) or "juicer"
    message = renamed_flag(sys.argv[1:], renames or {})
    if message:
        raise SystemExit(f"{prog}: {message}")
    setup_logging()
    try:
        return main()
    except draccus.utils.ParsingError as e:
        raise SystemExit(f"{prog}: {_root_cause(e)}") from e
    except USER_ERRORS as e:
        raise SystemExit(f"{prog}: {e}") from e


def generator_command(config_class: type, run: Callable[[Any], Any], kept: str) -> Callable[[Any], Any]:
    """The `@parser.wrap()` function of a generator command: parse `config_class`, `run` it, and end with
    the report's summary line (`kept` names what its episodes are)."""
    from lerobot.configs import parser

    def command(cfg):
        report = run(cfg)
        logging.getLogger(run.__module__).info(report.summary(kept))
        return report

    command.__annotations__ = {"cfg": config_class}  # what parser.wrap parses the command line into
    return parser.wrap()(command)
