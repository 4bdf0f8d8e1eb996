"""Scale-out on Ray: episodes/s with 1 and 2 Ray nodes of one CPU each on this machine, Ray's overhead per
episode, and a projection from the measured per-episode cost of the hours to generate 500 successes per
task on 256 cores.

    PYTHONPATH=. python benchmarks/bench_scale.py --episodes 32 [--steps 0] [--task peg_in_hole]

What is measured (scripted SO-100 expert, state-only, the real generator runner with `--ray.address`):
- `inline`: the episodes recorded and written one after another in this process (`generate_episodes` with
  the same writer a Ray task uses): the cost of an episode on one core, with no Ray;
- `ray N`: a cluster of N nodes (one CPU each) started here, the same episodes through `generate`. The
  driver connects first and warms every node up with one run, so the Ray workers' imports are not timed
  (the first episode of a Ray worker pays them once, as every local worker does).
- `two processes`: the same episodes split between two processes without Ray, timed together after each
  warmed up: the speedup this machine's two cores give at best, the reference for the 2-node figure.
Ray's overhead per episode = (ray-1 wall time − inline time) / episodes. The ray-1 wall time is the whole
`generate` call, so this includes each run's fixed costs (the node check, each Ray worker making the run's env,
the merge and the card), spread over `--episodes`: more episodes give a smaller figure.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

PROJECTION_SUCCESSES = 500
PROJECTION_CORES = 256


def _setup(task: str, steps: int):
    from lerobot_juicer.datagen.demos import ScriptedExpertFactory
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(task=task, robot="so100", obs_type="state")
    producer = ExpertProducer(ScriptedExpertFactory(task), max_steps=steps or env_cfg.max_episode_steps)
    return env_cfg, producer


def _gen(root: Path, episodes: int, address: str | None, seed: int):
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig, RayConfig

    return GenerationConfig(
        dataset=DatasetConfig(repo_id="bench/scale", root=root, num_episodes=episodes),
        seed=seed,
        keep_failures=True,
        max_attempts=1,
        ray=RayConfig(address=address),
    )


def _generate(env_cfg, producer, gen):
    from lerobot_juicer.datagen.dataset.generate import generate

    return generate(
        gen,
        env_cfg.sim_kwargs(),
        env_cfg.dataset_features(),
        env_cfg.fps,
        "so100_follower",
        producer,
        generator="bench_scale",
    )


def inline(
    env_cfg, producer, episodes: int, seed: int, tmp: Path, indices: range | None = None, barrier=None
) -> tuple[float, int]:
    """Seconds to record and write `episodes` episodes (or those of `indices`) in this process; and how
    many succeeded. With a `barrier`, the timing starts once every party has warmed up."""
    from lerobot_juicer.datagen.dataset.generate import _dataset_spec
    from lerobot_juicer.datagen.dataset.jobs import EpisodeJob, EventList, InlineWriter, generate_episodes
    from lerobot_juicer.datagen.dataset.writer import WorkDir
    from lerobot_juicer.envs.env import JuicerEnv

    gen = _gen(tmp / "inline", episodes, None, seed)
    work = WorkDir(gen.dataset.local_root())
    work.prepare(resume=False, overwrite=True)
    spec = _dataset_spec(gen, env_cfg.sim_kwargs(), env_cfg.dataset_features(), env_cfg.fps, "x", None)
    env = JuicerEnv(**env_cfg.sim_kwargs())
    warm = EpisodeJob(0, [10_000], env_cfg.sim_kwargs(), producer, spec, work.root, seed, 1, True)
    generate_episodes(warm, env, work, InlineWriter(spec, work, EventList()), EventList())
    indices = list(indices if indices is not None else range(episodes))
    job = EpisodeJob(0, indices, env_cfg.sim_kwargs(), producer, spec, work.root, seed, 1, True)
    events = EventList()
    if barrier is not None:
        barrier.wait()
    start = time.perf_counter()
    generate_episodes(job, env, work, InlineWriter(spec, work, events), events)
    seconds = time.perf_counter() - start
    env.close()
    return seconds, sum(bool(meta.get("success")) for _, _, meta in events)


def _inline_share(task: str, steps: int, episodes: int, seed: int, tmp: str, half: int, barrier, out) -> None:
    env_cfg, producer = _setup(task, steps)
    share = range(half * episodes // 2, (half + 1) * episodes // 2)
    out.put(inline(env_cfg, producer, episodes, seed, Path(tmp) / f"half{half}", share, barrier)[0])


def two_processes(task: str, steps: int, episodes: int, seed: int, tmp: Path) -> float:
    """Wall seconds for two processes with no Ray, started together after warming up, to record the same
    `episodes` between them (half each): what this machine's two cores give at best."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    barrier, out = ctx.Barrier(2), ctx.Queue()
    args = (task, steps, episodes, seed, str(tmp))
    procs = [ctx.Process(target=_inline_share, args=(*args, half, barrier, out)) for half in (0, 1)]
    for p in procs:
        p.start()
    seconds = max(out.get() for _ in procs)
    for p in procs:
        p.join()
    return seconds


def on_ray(env_cfg, producer, nodes: int, episodes: int, seed: int, tmp: Path) -> tuple[float, int]:
    """Wall seconds of `generate` for `episodes` episodes on a fresh cluster of `nodes` one-CPU nodes."""
    import ray

    from lerobot_juicer.testing.ray_local import local_cluster

    with local_cluster(nodes) as cluster:
        try:
            ray.init(address=cluster.address, log_to_driver=False)  # kept across both runs: warm workers
            _generate(env_cfg, producer, _gen(tmp / f"warm{nodes}", nodes, cluster.address, seed + 50_000))
            start = time.perf_counter()
            report = _generate(env_cfg, producer, _gen(tmp / f"ray{nodes}", episodes, cluster.address, seed))
            seconds = time.perf_counter() - start
        finally:
            ray.shutdown()
    return seconds, report.successes


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="peg_in_hole")
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--steps", type=int, default=0, help="steps per episode (0: the task's limit)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env_cfg, producer = _setup(args.task, args.steps)
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
        tmp = Path(tmp)
        t_inline, ok_inline = inline(env_cfg, producer, args.episodes, args.seed, tmp)
        t_pair = two_processes(args.task, args.steps, args.episodes, args.seed, tmp)
        t1, ok1 = on_ray(env_cfg, producer, 1, args.episodes, args.seed, tmp)
        t2, ok2 = on_ray(env_cfg, producer, 2, args.episodes, args.seed, tmp)
    n = args.episodes
    success = ok_inline / n
    per_episode = t_inline / n
    speedup = t1 / t2
    efficiency = speedup / 2
    results = {
        "task": args.task,
        "episodes": n,
        "inline_s_per_episode": round(per_episode, 2),
        "inline_success_rate": round(success, 3),
        "ray1_episodes_per_s": round(n / t1, 4),
        "ray2_episodes_per_s": round(n / t2, 4),
        "speedup_2_nodes": round(speedup, 2),
        "reference_speedup_2_processes_no_ray": round(t_inline / t_pair, 2),
        "ray_overhead_s_per_episode": round((t1 - t_inline) / n, 2),
        "ray2_successes_per_core_hour": round(ok2 / (2 * t2) * 3600, 1),
        "successes_ray1_ray2": [ok1, ok2],
    }
    if success > 0:
        core_s = PROJECTION_SUCCESSES / success * (t1 / n)  # one core's seconds, Ray overhead included
        results[f"projected_hours_{PROJECTION_SUCCESSES}_successes_on_{PROJECTION_CORES}_cores"] = round(
            core_s / (PROJECTION_CORES * efficiency) / 3600, 3
        )
        results["projection_assumes"] = (
            f"measured success rate and ray-1 cost per episode; the 2-node efficiency {efficiency:.2f} held "
            f"at {PROJECTION_CORES} cores; the merge (once per dataset) not included"
        )
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
