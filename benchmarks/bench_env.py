"""Env step+render throughput: our env vs raw MuJoCo on the same model vs gym-aloha's insertion env.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_env.py --aloha-python /path/to/aloha-venv/bin/python

gym-aloha pins an older MuJoCo, so it runs in its own virtual environment (`python -m venv X &&
X/bin/pip install gym-aloha`), driven through a subprocess; without `--aloha-python` its row is skipped.
Targets (issue 3): ours within 20% of raw; at least 20x gym-aloha in camera frames per second.
Any registered task runs, the tabletop domains' included (`--task drawer_crayon_box_top`).

    .venv/bin/python benchmarks/bench_env.py --state-api --task mailbox --steps 300

`--state-api` measures what success checks cost: a state-only env step against one `env.state()`
snapshot plus the five ScalingUp predicates on names of the scene (target: under 10 % of a step), in
`--rounds` alternating rounds of thread CPU time; the ratio is the median of the rounds' ratios. The
step's own figure includes the snapshot and checks of the task's success evaluation.

    .venv/bin/python benchmarks/bench_env.py --noslip --steps 2000 --rounds 5

`--noslip` measures instead what MuJoCo's no-slip pass costs: state-only env steps/s (no rendering) with
the scene's no-slip iterations and with none, toggled on the same compiled model
(`env.model.opt.noslip_iterations`), in alternating rounds; median of the rounds. The arm holds its home
pose, so the contacts solved are the parts resting on the table.

    .venv/bin/python benchmarks/bench_env.py --task one_leg --screw
    .venv/bin/python benchmarks/bench_env.py --screw-cost --steps 300 --rounds 5

`--screw` builds the task with its screw threads (`--env.screw=true`), so the first table compares the
threaded env with raw MuJoCo on the threaded model (raw skips the thread's per-substep capture check).
`--screw-cost` measures what a thread costs per state-only `one_leg` step on SO-100 (no rendering), in
thread CPU time over alternating rounds: without threads, with threads and the leg lying free (the
carrier's two joints and the capture check each substep), and with the leg caught by the thread and
standing in it (the weld and the helix equality in the solver as well).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

ALOHA_SNIPPET = """
import json, sys, time, gymnasium as gym, gym_aloha, numpy as np
size, steps = int(sys.argv[1]), int(sys.argv[2])
env = gym.make("gym_aloha/AlohaInsertion-v0", obs_type="pixels", observation_width=size, observation_height=size)
env.reset(seed=0)
rng = np.random.default_rng(0)
env.step(env.action_space.sample())
t = time.perf_counter()
for _ in range(steps):
    env.step(env.action_space.sample())
dt = time.perf_counter() - t
print(json.dumps({"steps_per_s": steps / dt, "cameras": 1}))
"""


def bench_ours(size: int, steps: int, task: str, robot: str, screw: bool = False) -> dict:
    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(task=task, robot=robot, image_size=(size, size), task_options=_options(screw))
    obs, _ = env.reset(seed=0)
    action = obs["agent_pos"]
    env.step(action)  # the renderer is created lazily on the first frame
    t = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    dt = time.perf_counter() - t
    return {"steps_per_s": steps / dt, "cameras": 2}


def _options(screw: bool) -> dict:
    return {"screw": True} if screw else {}


def bench_raw(size: int, steps: int, task: str, robot: str, screw: bool = False) -> dict:
    """The same compiled model and control period with bare mj_step + mujoco.Renderer calls."""
    import mujoco

    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(task=task, robot=robot, image_size=(size, size), task_options=_options(screw))
    env.reset(seed=0)
    model, data = env.model, env.data
    ctrl = data.ctrl.copy()
    renderer = mujoco.Renderer(model, size, size)
    cams = [model.camera("front").id, model.camera("robot/wrist").id]
    n_sub = env.options.n_substeps

    def one_step():
        data.ctrl[:] = ctrl
        for _ in range(n_sub):
            mujoco.mj_step(model, data)
        for cam in cams:
            renderer.update_scene(data, cam)
            renderer.render()

    one_step()
    t = time.perf_counter()
    for _ in range(steps):
        one_step()
    dt = time.perf_counter() - t
    return {"steps_per_s": steps / dt, "cameras": 2}


def bench_noslip(steps: int, rounds: int, task: str, robot: str) -> dict[int, list[float]]:
    """State-only steps/s per no-slip iteration count (the scene's first, then 0), one entry per round."""
    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    scene = env.options.noslip_iterations
    if scene == 0:
        raise SystemExit("the scene already runs without the no-slip pass: nothing to compare")
    rates: dict[int, list[float]] = {scene: [], 0: []}
    for _ in range(rounds):
        for iterations in rates:
            env.model.opt.noslip_iterations = iterations
            obs, _ = env.reset(seed=0)
            action = obs["agent_pos"]
            env.step(action)
            t = time.perf_counter()
            for _ in range(steps):
                env.step(action)
            rates[iterations].append(steps / (time.perf_counter() - t))
    env.close()
    return rates


def print_table(header: str, rows: list[str]) -> None:
    print(header)
    print("-" * len(header))
    for row in rows:
        print(row)


def report_noslip(args) -> None:
    rates = bench_noslip(args.steps, args.rounds, args.task, args.robot)
    medians = {iterations: statistics.median(r) for iterations, r in rates.items()}
    scene, off = next(iter(rates)), medians[0]
    print(
        f"{args.task} on {args.robot}, obs_type=state (no rendering), control at 30 fps; "
        f"median of {args.rounds} alternating rounds of {args.steps} steps"
    )
    rows = []
    for iterations, median in medians.items():
        runs = " ".join(f"{r:.0f}" for r in rates[iterations])
        label = f"{iterations} (scene)" if iterations == scene else "0 (off)"
        rows.append(f"{label:>17} | {median:>8.1f} | {runs:<30} | {median / off:.3f} of off")
    print_table(f"{'noslip_iterations':>17} | {'steps/s':>8} | {'rounds (steps/s)':<30} | ratio", rows)
    print(f"the no-slip pass costs {1 - medians[scene] / off:.1%} of the step rate without it")


def bench_screw_cost(steps: int, rounds: int) -> dict[str, list[float]]:
    """Seconds of thread CPU time per state-only one_leg step on SO-100, one entry per round, for the
    scene without threads, with threads and the leg lying free, and with the leg caught by the thread."""
    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.testing.legged_table_states import simulate, stand_leg_over_socket

    plain = JuicerEnv(task="one_leg", robot="so100", obs_type="state")
    threaded = JuicerEnv(task="one_leg", robot="so100", obs_type="state", task_options={"screw": True})
    # The arm holds its home pose in every scene: the reset's joint reading is the action.
    plain_hold = plain.reset(seed=0)[0]["agent_pos"]
    threaded_hold = threaded.reset(seed=0)[0]["agent_pos"]
    free_state = threaded.get_state()
    stand_leg_over_socket(threaded)
    simulate(threaded, 0.5)
    if not any(threaded.task_impl.threads.engaged(threaded.data)):
        raise SystemExit("the leg stood in the socket was not caught by the thread: nothing to measure")
    caught_state = threaded.get_state()
    scenes = {
        "no threads": (plain, plain.get_state(), plain_hold),
        "threads, leg free": (threaded, free_state, threaded_hold),
        "threads, leg caught": (threaded, caught_state, threaded_hold),
    }
    seconds: dict[str, list[float]] = {name: [] for name in scenes}
    for _ in range(rounds):
        for name, (env, state, hold) in scenes.items():
            env.set_state(state)
            env.step(hold)
            t = time.thread_time()
            for _ in range(steps):
                env.step(hold)
            seconds[name].append((time.thread_time() - t) / steps)
    plain.close()
    threaded.close()
    return seconds


def report_screw_cost(args) -> None:
    seconds = bench_screw_cost(args.steps, args.rounds)
    medians = {name: statistics.median(s) for name, s in seconds.items()}
    base = medians["no threads"]
    print(
        f"one_leg on so100, obs_type=state (no rendering), control at 30 fps; thread CPU time, "
        f"median of {args.rounds} alternating rounds of {args.steps} steps"
    )
    rows = [
        f"{name:<20} | {1e3 * median:>8.2f} | {' '.join(f'{1e3 * s:.2f}' for s in seconds[name]):<34} |"
        f" {median / base - 1:+.1%}"
        for name, median in medians.items()
    ]
    print_table(f"{'scene':<20} | {'ms/step':>8} | {'rounds (ms)':<34} | vs no threads", rows)


def bench_state_api(steps: int, rounds: int, task: str, robot: str) -> dict[str, float | str]:
    """Seconds per state-only env step, and per snapshot + the five predicates, on one settled scene;
    the two are timed in alternating rounds as CPU time of this thread (MuJoCo steps in it), so that on a
    shared machine neither waiting for a core nor a change of load between rounds counts."""
    from lerobot_juicer.envs import state_api
    from lerobot_juicer.envs.env import JuicerEnv

    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    obs, _ = env.reset(seed=0)
    action = obs["agent_pos"]
    state = env.state()
    objects = list(state.objects)
    a, b = objects[-1], objects[0]  # a free object last in body order, and the table
    jointed = next(
        (n for n in state.names() if state.joint(n) is not None and state.joint(n).kind != "free"), None
    )

    def checks() -> None:
        s = env.state()
        state_api.check_contact(s, a, b)
        state_api.check_on_top_of(s, a, b)
        state_api.check_inside(s, a, b)
        if jointed is not None:
            state_api.check_activated(s, jointed)
            state_api.check_deactivated(s, jointed)

    env.step(action)
    checks()
    step_s, checks_s = [], []
    for _ in range(rounds):
        t = time.thread_time()
        for _ in range(steps):
            env.step(action)
        step_s.append((time.thread_time() - t) / steps)
        t = time.thread_time()
        for _ in range(steps):
            checks()
        checks_s.append((time.thread_time() - t) / steps)
    env.close()
    ratios = sorted(c / s for c, s in zip(checks_s, step_s, strict=True))
    return {
        "step_s": statistics.median(step_s),
        "checks_s": statistics.median(checks_s),
        "ratio": statistics.median(ratios),
        "ratio_range": (ratios[0], ratios[-1]),
        "jointed": jointed or "none",
    }


def report_state_api(args) -> None:
    r = bench_state_api(args.steps, args.rounds, args.task, args.robot)
    print(
        f"{args.task} on {args.robot}, obs_type=state, control at 30 fps; "
        f"median of {args.rounds} alternating rounds of {args.steps} steps each"
    )
    print(f"env step (physics + task evaluation): {1e3 * r['step_s']:.2f} ms")
    print(f"snapshot + 5 predicates (joint: {r['jointed']}): {1e3 * r['checks_s']:.3f} ms")
    low, high = r["ratio_range"]
    print(f"ratio: {r['ratio']:.1%} of a step, rounds {low:.1%}..{high:.1%} (target: under 10%)")


def bench_aloha(python: str, size: int, steps: int) -> dict | None:
    out = subprocess.run(
        [python, "-c", ALOHA_SNIPPET, str(size), str(steps)],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": os.environ["MUJOCO_GL"]},
        timeout=900,
    )
    if out.returncode != 0:
        print(f"gym-aloha failed: {out.stderr[-500:]}", file=sys.stderr)
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[96, 224])
    parser.add_argument("--steps", type=int, default=None, help="timed steps (default 150; --noslip 2000)")
    parser.add_argument("--aloha-steps", type=int, default=20)
    parser.add_argument("--task", default="one_leg")
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--aloha-python", default=None, help="python of a venv with gym-aloha installed")
    parser.add_argument("--noslip", action="store_true", help="compare state-only steps/s without no-slip")
    parser.add_argument("--rounds", type=int, default=5, help="--noslip/--state-api: alternating rounds")
    parser.add_argument("--state-api", action="store_true", help="cost of a snapshot + five predicates")
    parser.add_argument("--screw", action="store_true", help="build the task with its screw threads")
    parser.add_argument("--screw-cost", action="store_true", help="cost of a screw thread per one_leg step")
    args = parser.parse_args()
    if args.steps is None:
        args.steps = 2000 if args.noslip else 150
    if args.noslip:
        report_noslip(args)
        return
    if args.state_api:
        report_state_api(args)
        return
    if args.screw_cost:
        report_screw_cost(args)
        return

    threads = ", screw threads" if args.screw else ""
    print(
        f"{args.task}{threads} on {args.robot}, control at 30 fps, {os.environ['MUJOCO_GL']} rendering, no shadows"
    )
    header = f"{'size':>5} | {'env':<22} | {'steps/s':>8} | {'camera frames/s':>15} | {'ratio':>22}"
    print(header)
    print("-" * len(header))
    for size in args.sizes:
        ours = bench_ours(size, args.steps, args.task, args.robot, args.screw)
        raw = bench_raw(size, args.steps, args.task, args.robot, args.screw)
        aloha = bench_aloha(args.aloha_python, size, args.aloha_steps) if args.aloha_python else None
        ours_fps = ours["steps_per_s"] * ours["cameras"]
        rows = [("juicer (2 cameras)", ours, f"{ours['steps_per_s'] / raw['steps_per_s']:.2f} of raw")]
        rows.append(("raw mj_step+Renderer", raw, "1.00 of raw"))
        if aloha is not None:
            aloha_fps = aloha["steps_per_s"] * aloha["cameras"]
            rows.append(("gym-aloha insertion", aloha, f"juicer = {ours_fps / aloha_fps:.1f}x aloha"))
        for name, r, ratio in rows:
            print(
                f"{size:>5} | {name:<22} | {r['steps_per_s']:>8.1f} | {r['steps_per_s'] * r['cameras']:>15.1f} |"
                f" {ratio:>22}"
            )


if __name__ == "__main__":
    main()
