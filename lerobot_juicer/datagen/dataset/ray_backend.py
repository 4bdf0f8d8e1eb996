"""The `ray` backend: a job's episodes as Ray tasks over the cluster of `--ray.address`.

Each task records `--ray.episodes_per_task` consecutive indices with the shared `generate_episodes`
loop and writes each kept episode's part itself, into the work folder every node mounts; the driver
only counts the outcomes and, once all are in, merges the parts as for local workers. Invariants:
- a part is committed by one rename (`write_part`), so a task killed with its worker or node leaves
  only whole parts; Ray runs it again (`--ray.max_retries`), and the rerun skips the indices whose
  part is already there and reports them from their `part.json`: nothing is lost or counted twice;
- the env and the producer (the policy, for harvest) are loaded once per Ray worker process and kept
  for the next task of the same run, not loaded per episode.
"""

from __future__ import annotations

import json
import logging
from dataclasses import replace

from lerobot_juicer.datagen.dataset.jobs import EpisodeJob, EventList, InlineWriter, generate_episodes
from lerobot_juicer.datagen.dataset.ray_cluster import check_nodes, connect, import_ray, required_modules
from lerobot_juicer.datagen.dataset.writer import PART_META, WorkDir

logger = logging.getLogger(__name__)

WAIT_S = 5.0
# This Ray worker process's loaded run: the job's object id → (job, env). One run at a time.
_LOADED: dict[str, tuple[EpisodeJob, object]] = {}


def run(gen, job: EpisodeJob, work: WorkDir, progress) -> None:
    ray = import_ray()
    connected_here = connect(gen.ray.address)
    try:
        check_nodes(required_modules(job.producer), work.path)
        _run_tasks(ray, gen.ray, job, work, progress)
    finally:
        if connected_here:
            ray.shutdown()


def _run_tasks(ray, cfg, job: EpisodeJob, work: WorkDir, progress) -> None:
    job_ref = ray.put(replace(job, indices=[]))
    task = ray.remote(num_cpus=cfg.num_cpus, num_gpus=cfg.num_gpus, max_retries=cfg.max_retries)(_run_chunk)
    n = cfg.episodes_per_task
    chunks = [job.indices[i : i + n] for i in range(0, len(job.indices), n)]
    # The job goes inside a list, so Ray hands the task its id and the task fetches it only once.
    pending = {task.remote([job_ref], c, chunk): chunk for c, chunk in enumerate(chunks)}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=WAIT_S)
            if not done:
                _check_capacity(ray, cfg)
            for ref in done:
                chunk = pending.pop(ref)
                try:
                    events = ray.get(ref)
                except Exception as e:
                    raise RuntimeError(
                        f"episodes {chunk[0]}–{chunk[-1]} failed on the Ray cluster ({type(e).__name__}: "
                        f"{e}); completed episodes are kept under {work.path}, rerun with --resume=true"
                    ) from e
                for kind, _, meta in events:
                    progress.consume(kind, meta)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def _check_capacity(ray, cfg) -> None:
    """Raise if no live node could start a task any more (every node with CPUs is gone)."""
    total = ray.cluster_resources()
    if total.get("CPU", 0) < cfg.num_cpus or total.get("GPU", 0) < cfg.num_gpus:
        raise RuntimeError(
            f"the Ray cluster has {total.get('CPU', 0):g} CPUs and {total.get('GPU', 0):g} GPUs left, fewer "
            f"than one task holds (--ray.num_cpus={cfg.num_cpus:g}, --ray.num_gpus={cfg.num_gpus:g}); "
            "completed episodes are kept, rerun with --resume=true"
        )


def _run_chunk(job_box: list, chunk_id: int, indices: list[int]) -> list[tuple]:
    """A Ray task: record `indices` and return their events; already committed parts are reported as is."""
    job, env = _loaded(job_box[0])
    work = WorkDir(job.work_root)
    events = EventList()
    todo = []
    for index in indices:
        meta_file = work.part_dir(index) / PART_META
        if meta_file.exists():  # committed by an earlier run of this task, which died before it returned
            events.put(("episode", index, json.loads(meta_file.read_text())))
        else:
            todo.append(index)
    mine = replace(job, worker_id=chunk_id, indices=todo)
    generate_episodes(mine, env, work, InlineWriter(job.spec, work, events), events)
    return list(events)


def _loaded(job_ref) -> tuple[EpisodeJob, object]:
    """The run's job and env in this worker process, fetched and made at its first task."""
    key = job_ref.hex()
    if key not in _LOADED:
        import ray

        from lerobot_juicer.envs.env import JuicerEnv

        for _, old_env in _LOADED.values():
            old_env.close()
        _LOADED.clear()
        job = ray.get(job_ref)
        _LOADED[key] = (job, JuicerEnv(**job.env_kwargs))
    return _LOADED[key]
