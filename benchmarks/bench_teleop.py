"""Teleop pacing benchmark: how closely a paced episode's frames keep to the wall clock.

    .venv/bin/python benchmarks/bench_teleop.py [--frames 90] [--obs-types state pixels_agent_pos] [--size 96]

Records one scripted-key episode per observation type through `TeleopSession` (the path
`juicer-demos --teleop.type=…` takes, without a view), noting the wall-clock time of every frame, and
compares it with the frame's dataset timestamp (frame index / fps). Also reports the unpaced time per
step: the machine keeps real time only while that stays below 1/fps.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lerobot_juicer.datagen.teleop import TeleopSession, make_teleop_expert
from lerobot_juicer.datagen.teleop.view import View
from lerobot_juicer.envs.env import JuicerEnv


class Clock(View):
    def __init__(self):
        self.times: list[float] = []

    def show(self, env, observation, episode=None):
        self.times.append(time.perf_counter())


def run(obs_type: str, frames: int, size: int, fps: int, realtime: bool) -> dict:
    env = JuicerEnv(task="peg_in_hole", obs_type=obs_type, image_size=(size, size), fps=fps)
    clock = Clock()
    steps = ["w"] * (frames // 2) + ["e"] * (frames - frames // 2)
    with TeleopSession(
        make_teleop_expert("scripted", steps=steps), view="none", realtime=realtime
    ) as session:
        session.views.append(clock)
        episode = session(env, seed=0)
        restarts = session.live.pacer.restarts if realtime else 0
    env.close()
    shown = np.asarray(clock.times[1:])  # after each step; pacing starts with the first
    elapsed = shown - shown[0]
    due = np.arange(len(elapsed)) / fps
    return {
        "frames": len(episode),
        "wall_s": elapsed[-1],
        "due_s": due[-1],
        "error_pct": 100 * (elapsed[-1] - due[-1]) / due[-1],
        "max_frame_error_ms": 1000 * np.abs(elapsed - due).max(),
        "ms_per_step": 1000 * elapsed[-1] / (len(elapsed) - 1),
        "restarts": restarts,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--obs-types", nargs="+", default=["state", "pixels_agent_pos"])
    parser.add_argument("--size", type=int, default=96, help="camera size of pixel observations")
    parser.add_argument("--fps", type=int, default=30)
    args = parser.parse_args()
    print("obs_type          paced  frames  wall s  due s  error %  max frame error ms  ms/step  restarts")
    for obs_type in args.obs_types:
        for realtime in (False, True):
            r = run(obs_type, args.frames, args.size, args.fps, realtime)
            print(
                f"{obs_type:<17} {realtime!s:<6} {r['frames']:>6}  {r['wall_s']:6.2f}  {r['due_s']:5.2f}  "
                f"{r['error_pct']:+7.1f}  {r['max_frame_error_ms']:18.1f}  {r['ms_per_step']:7.1f}  {r['restarts']:>8}"
            )


if __name__ == "__main__":
    main()
