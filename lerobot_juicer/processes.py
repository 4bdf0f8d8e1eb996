"""Child processes that never outlive the process that started them.

Two mechanisms, because neither covers every exit: the parent-death signal (Linux `prctl`) kills a direct
child even when its parent is SIGKILLed, and a process group lets a parent that is still running (an
exception, Ctrl-C, SIGTERM) take down the child's own children too.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from functools import partial
from pathlib import Path

# Resolved once at import: a `preexec_fn` runs between fork and exec, where loading a library is unsafe.
_PRCTL = None
if sys.platform.startswith("linux"):
    import ctypes

    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
_PR_SET_PDEATHSIG = 1
# Seconds a child's process group has to exit after SIGTERM before it is SIGKILLed.
GRACE_S = 10.0


def die_with_parent(parent_pid: int) -> bool:
    """Ask the OS to kill this process the moment the process that started it dies, even by SIGKILL.

    The signal fires when the parent's thread that started this process ends. Linux only: returns False
    elsewhere, where callers poll their parent instead.
    """
    granted = _PRCTL is not None and _PRCTL(_PR_SET_PDEATHSIG, signal.SIGKILL) == 0
    if os.getppid() != parent_pid:  # the parent was gone before the request took effect
        os._exit(1)
    return granted


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises SystemExit (so `finally` clauses run) instead of ending at once."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGTERM the child's process group, then SIGKILL whatever is left of it after `GRACE_S`."""
    for sig, wait_s in ((signal.SIGTERM, GRACE_S), (signal.SIGKILL, None)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def run_child(cmd: Sequence[str], log: Path) -> int:
    """Run `cmd` with stdout and stderr in `log`; return its exit code.

    The child leads a process group of its own and is killed with it when this process leaves the call
    in any way but the child's exit (an exception, Ctrl-C, SIGTERM), and by the parent-death signal when
    this process is SIGKILLed.
    """
    preexec = partial(die_with_parent, os.getpid()) if _PRCTL is not None else None
    with Path(log).open("w") as f:
        proc = subprocess.Popen(
            list(cmd), stdout=f, stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=preexec
        )
        try:
            with _sigterm_raises():
                return proc.wait()
        finally:
            if proc.returncode is None:
                _kill_group(proc)
