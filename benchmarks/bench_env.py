"""Env step+render throughput: our env vs raw MuJoCo on the same model vs gym-aloha's insertion env.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_env.py --aloha-python /path/to/aloha-venv/bin/python

gym-aloha pins an older MuJoCo, so it runs in its own virtual environment (`python -m venv X &&
X/bin/pip install gym-aloha`), driven through a subprocess; without `--aloha-python` its row is skipped.
Targets (issue 3): ours within 20% of raw; at least 20x gym-aloha in camera frames per second.
"""

from __future__ import annotations

import argparse
import json
import os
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


def bench_ours(size: int, steps: int, task: str, robot: str) -> dict:
    from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv

    env = JuicerAssemblyEnv(task=task, robot=robot, image_size=(size, size))
    obs, _ = env.reset(seed=0)
    action = obs["agent_pos"]
    env.step(action)  # the renderer is created lazily on the first frame
    t = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    dt = time.perf_counter() - t
    return {"steps_per_s": steps / dt, "cameras": 2}


def bench_raw(size: int, steps: int, task: str, robot: str) -> dict:
    """The same compiled model and control period with bare mj_step + mujoco.Renderer calls."""
    import mujoco

    from lerobot_juicer.envs.assembly_env import JuicerAssemblyEnv

    env = JuicerAssemblyEnv(task=task, robot=robot, image_size=(size, size))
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
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--aloha-steps", type=int, default=20)
    parser.add_argument("--task", default="one_leg")
    parser.add_argument("--robot", default="so100")
    parser.add_argument("--aloha-python", default=None, help="python of a venv with gym-aloha installed")
    args = parser.parse_args()

    print(f"{args.task} on {args.robot}, control at 30 fps, {os.environ['MUJOCO_GL']} rendering, no shadows")
    header = f"{'size':>5} | {'env':<22} | {'steps/s':>8} | {'camera frames/s':>15} | {'ratio':>22}"
    print(header)
    print("-" * len(header))
    for size in args.sizes:
        ours = bench_ours(size, args.steps, args.task, args.robot)
        raw = bench_raw(size, args.steps, args.task, args.robot)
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
