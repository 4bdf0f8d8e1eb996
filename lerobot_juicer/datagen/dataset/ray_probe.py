"""What a Ray node is asked before any episode runs there.

This module is sent to the nodes by value (its source, not its import path), so that a node which lacks
this package can still answer that it lacks it; it imports only the standard library.
"""

from __future__ import annotations


def probe_node(modules: list[str], distributions: list[str], marker: str) -> dict:
    """Which of `modules` the node cannot import, the versions of `distributions` installed there (None:
    not installed), and whether it sees the file `marker` (the work folder is shared)."""
    import importlib.metadata
    import importlib.util
    import os
    import socket

    def version(name: str) -> str | None:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return None

    def importable(name: str) -> bool:
        try:
            return importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            return False

    return {
        "host": socket.gethostname(),
        "missing": [m for m in modules if not importable(m)],
        "versions": {d: version(d) for d in distributions},
        "sees_work": os.path.exists(marker),
    }
