"""Process checks for the tests that kill generators and pipelines."""

from pathlib import Path


def is_running(pid: int) -> bool:
    """Whether `pid` is alive; a zombie has exited (only its exit status waits to be collected)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")
