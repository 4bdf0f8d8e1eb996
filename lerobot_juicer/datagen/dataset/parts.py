"""Each worker's dataset writer, in a process of its own beside the worker that records.

Encoding and LeRobot's parquet writing cost about as much CPU as simulating and rendering the frames
(bench_writer.py prints both). In a thread they shared the recorder's interpreter lock, so one worker
ran at half speed; in their own process they run on another core while the next episode is recorded.
The "episode" event is sent by the writer only once the part is finalized on disk, so progress and
`--resume` count exactly the completed parts. At most one recorded episode waits for the writer.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_lib

from lerobot_juicer.datagen.dataset.writer import DatasetSpec, WorkDir, write_part
from lerobot_juicer.datagen.recording.episode import Episode
from lerobot_juicer.processes import die_with_parent

_POLL_S = 1.0


class PartWriter:
    """Writes recorded episodes as parts in a background process; `close` waits for the last one."""

    def __init__(self, spec: DatasetSpec, work: WorkDir, events):
        ctx = mp.get_context("spawn")  # the recorder's renderer and threads are never inherited
        self.jobs = ctx.Queue(maxsize=1)
        self.process = ctx.Process(
            target=_write_parts,
            args=(spec, work.root, self.jobs, events, os.getpid()),
            name="juicer-writer",
        )
        self.process.start()

    def submit(self, index: int, episode: Episode, meta: dict) -> None:
        while True:
            self._check_alive()
            try:
                self.jobs.put((index, episode, meta), timeout=_POLL_S)
                return
            except queue_lib.Full:
                continue

    def close(self) -> None:
        if self.process.is_alive():
            self.jobs.put(None)
        self.process.join()
        self._check_alive(finished=True)

    def terminate(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
            self.process.join()

    def _check_alive(self, finished: bool = False) -> None:
        code = self.process.exitcode
        if code not in (None, 0) or (code == 0 and not finished):
            raise RuntimeError(
                f"the dataset writer process stopped (exit code {code}; its traceback is printed above); "
                "completed episodes are kept, rerun with --resume=true"
            )


def _write_parts(spec: DatasetSpec, root, jobs, events, parent_pid: int) -> None:
    killed_with_parent = die_with_parent(parent_pid)
    work = WorkDir(root)
    while True:
        try:
            job = jobs.get(timeout=_POLL_S)
        except queue_lib.Empty:
            if not killed_with_parent and os.getppid() != parent_pid:
                return  # orphaned: the run is over
            continue
        if job is None:
            return
        index, episode, meta = job
        write_part(spec, work, index, episode, meta)
        events.put(("episode", index, meta))
