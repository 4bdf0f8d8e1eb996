"""Command-line entry points: one `juicer_*.py` per command, each a config dataclass and a `main`."""
