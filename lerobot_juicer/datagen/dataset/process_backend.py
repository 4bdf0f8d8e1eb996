"""The `processes` backend: `--num_workers` worker processes on this machine, each with its own env and
part-writer process, each recording every `num_workers`-th episode of the batch."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_lib
import threading
from collections.abc import Callable
from dataclasses import replace

from lerobot_juicer.datagen.dataset.jobs import EpisodeJob, generate_episodes
from lerobot_juicer.datagen.dataset.parts import PartWriter, die_with_parent
from lerobot_juicer.datagen.dataset.writer import WorkDir


def run(gen, job: EpisodeJob, work: WorkDir, progress) -> None:
    """Run the job: here, in the user's process, with one worker, else in a worker process per stripe."""
    n_workers = max(1, min(gen.num_workers, len(job.indices)))
    jobs = [replace(job, worker_id=w, indices=job.indices[w::n_workers]) for w in range(n_workers)]
    ctx = mp.get_context("spawn")  # renderers are made in each worker, never inherited through fork
    events = ctx.Queue()  # from the workers (failures, done) and their writers (completed episodes)
    if len(jobs) == 1:
        # Recorded here (tracebacks, debuggers and teleop devices stay in the user's process); progress
        # is consumed beside it as the writer process finalizes each part.
        consumer = threading.Thread(
            target=_consume_events, args=(events, 1, progress.consume, [], work), daemon=True
        )
        consumer.start()
        _run_worker(jobs[0], events)
        consumer.join()
    else:
        procs = [ctx.Process(target=_worker_process, args=(j, events, os.getpid())) for j in jobs]
        for p in procs:
            p.start()
        try:
            _consume_events(events, len(jobs), progress.consume, procs, work)
        finally:
            for p in procs:
                if p.is_alive() and p.exitcode is None:
                    p.join(timeout=1)
                    p.terminate()


def _run_worker(job: EpisodeJob, events) -> None:
    """Generate the job's episodes; report each one through the `events` queue."""
    from lerobot_juicer.envs.env import JuicerEnv

    work = WorkDir(job.work_root)
    writer = PartWriter(job.spec, work, events)  # first: its start-up overlaps the env's and episode 1's
    env = None
    try:
        env = JuicerEnv(**job.env_kwargs)
        generate_episodes(job, env, work, writer, events)
        writer.close()
    finally:
        writer.terminate()  # after an error: the part in flight is discarded, completed ones are kept
        if env is not None:
            env.close()
    events.put(("worker_done", job.worker_id, {}))


def _worker_process(job: EpisodeJob, events, parent_pid: int) -> None:
    die_with_parent(parent_pid)
    _run_worker(job, events)


def _consume_events(
    events, n_workers: int, consume: Callable[[str, dict], None], procs: list, work: WorkDir
) -> None:
    """Feed every event to `consume` until each worker has said it is done."""
    finished = 0
    while finished < n_workers:
        try:
            kind, _, meta = events.get(timeout=5)
        except queue_lib.Empty:
            dead = [p for p in procs if not p.is_alive() and p.exitcode not in (0, None)]
            if dead:
                raise RuntimeError(
                    f"worker process exited with code {dead[0].exitcode}; completed episodes "
                    f"are kept under {work.path}, rerun with --resume=true"
                ) from None
            continue
        finished += kind == "worker_done"
        consume(kind, meta)
