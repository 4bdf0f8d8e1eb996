"""What a run's data depends on, so that `--resume` only continues a run that was started the same way.

A fingerprint is plain JSON: the generator's name, its config (less the flags that change how it runs,
not what it writes), the env's keyword arguments, the dataset features and the code version. Two runs
whose fingerprints are equal write the same kind of episodes; any differing field is named to the user.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

# Flags that say how a run goes or where it is kept, not what it writes (dotted, as on the command line).
RUN_ONLY_FIELDS = frozenset(
    {
        "resume",
        "overwrite",
        "num_workers",
        "ray",  # where the episodes run; their seeds, and so their data, are the same
        "dataset.push_to_hub",
        "dataset.private",
        "dataset.root",  # where the data goes; the work folder sits beside it anyway
        "teleop.port",  # how a leader arm is reached, which can change between sessions
        # juicer-explore: how the LLM is reached; the replies (cached, keyed by what shapes them) are the same.
        "offline",
        "llm_cache",
        "llm.api_base",
        "llm.api_key",
        "llm.timeout_s",
        "llm.backoff_s",
    }
)
FINGERPRINT_FILE = "fingerprint.json"


def canonical(value: Any) -> Any:
    """`value` as JSON would read it back (dataclasses as dicts, tuples as lists, paths as strings)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one dict of dotted names (`env.task`); anything else is a leaf."""
    if not isinstance(value, dict) or not value:
        return {prefix: value}
    out: dict[str, Any] = {}
    for key, item in value.items():
        out.update(flatten(item, f"{prefix}.{key}" if prefix else str(key)))
    return out


def differing_fields(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted names of the leaves that differ between two canonical dicts, missing ones included."""
    a, b = flatten(old), flatten(new)
    return sorted(k for k in a.keys() | b.keys() if a.get(k, _MISSING) != b.get(k, _MISSING))


_MISSING = object()


@cache
def code_version() -> dict[str, str | None]:
    """This package's version, its git commit when it runs from a checkout, and LeRobot's version."""
    root = Path(__file__).resolve().parents[3]
    commit = None
    if (root / ".git").exists():  # a source checkout (a directory, or a file in a git worktree)
        try:
            run = subprocess.run(
                ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
            )
            if run.returncode == 0 and run.stdout.strip():
                commit = run.stdout.strip()
        except (OSError, subprocess.TimeoutExpired):
            commit = None
    return {
        "lerobot_juicer": _version("lerobot_policy_juicer"),
        "git_commit": commit,
        "lerobot": _version("lerobot"),
    }


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def run_fingerprint(config: Any, env_kwargs: dict, features: dict, generator: str) -> dict[str, Any]:
    """The fingerprint of a generator run (`config`: its `GenerationConfig`, subclasses included).

    `config` is kept flat, under the names its flags have (`seed`, `dataset.repo_id`, `env.task`).
    """
    flat = flatten(canonical(config))
    return {
        "generator": generator,
        "config": {k: v for k, v in flat.items() if not _run_only(k)},
        "env": canonical(env_kwargs),
        "features": canonical(features),
        "code_version": code_version(),
    }


def _run_only(name: str) -> bool:
    return any(name == f or name.startswith(f + ".") for f in RUN_ONLY_FIELDS)


def fingerprint_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """The differing fields of two fingerprints, named as flags where they are flags (`seed`, not
    `config.seed`); the env's keyword arguments as `env.*`, like its flags."""
    names = {n.removeprefix("config.") for n in differing_fields(old, new)}
    return sorted(names)


def describe(fields: list[str], limit: int = 8) -> str:
    """`a, b, c` or `a, b, … (+3 more)`: field names short enough for one line."""
    shown = ", ".join(fields[:limit])
    return shown + (f", … (+{len(fields) - limit} more)" if len(fields) > limit else "")
