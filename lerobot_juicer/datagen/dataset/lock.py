"""One run at a time per folder: an exclusive `flock` on a lock file that also names the holder's pid.

The kernel releases a `flock` when its holder dies, however it dies, so a lock file left behind by a
killed run is simply taken over; only a live holder refuses a second run.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
from collections.abc import Iterator
from pathlib import Path

from lerobot_juicer.errors import UserError

logger = logging.getLogger(__name__)

LOCK_FILE = "LOCK"


class FolderLockedError(UserError):
    """Another live process holds the folder's lock."""


def _pid_in(path: Path) -> int | None:
    with contextlib.suppress(OSError, ValueError):
        return int(path.read_text().strip())
    return None  # missing, empty or garbled


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    return True


def _acquire(path: Path, busy_hint: str) -> int:
    """An open descriptor holding `path`'s exclusive lock, with this pid written in the file."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            holder = _pid_in(path)
            raise FolderLockedError(
                f"{path} is held by pid {holder if holder is not None else '(unknown)'}: another run is "
                f"using this folder; wait for it to end or stop it, or {busy_hint}"
            ) from None
        try:
            same_file = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same_file = False
        if same_file:
            break
        os.close(fd)  # the holder deleted the folder between our open and our lock: lock the new file
    previous = _pid_in(path)
    if previous is not None and previous != os.getpid():
        state = "still running, but not holding it" if _alive(previous) else "no longer running"
        logger.info("taking over the lock %s left by pid %d (%s)", path, previous, state)
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


@contextlib.contextmanager
def folder_lock(folder: Path, busy_hint: str) -> Iterator[Path]:
    """Hold `<folder>/LOCK` for the block; `folder` is created if needed and removed afterwards when the
    lock file was all it held. `busy_hint` ends the refusal message (what else the user can do)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise PermissionError(f"cannot create {folder}: {e}") from e
    path = folder / LOCK_FILE
    fd = _acquire(path, busy_hint)
    try:
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                path.unlink()
        os.close(fd)
        with contextlib.suppress(OSError):
            folder.rmdir()  # only when empty: a refused or finished run leaves nothing behind
