"""One batch of policy rollouts in a vector env, recorded step by step in buffers of fixed size.

Each step goes through LeRobot's own plumbing, as in `lerobot_eval.rollout`: `preprocess_observation`,
the env and policy processors, `select_action`. What is recorded is the env's own observation (uint8
HWC frames, float64 vectors) and each sub-env's `get_state()` before every action. Frames are appended
to a file per (sub-env, camera) as they are rendered and read back one at a time by whoever writes
them; vectors, states and actions go into arrays sized once for the longest episode, so that nothing
is allocated per step that outlives the step.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

PIXELS = "pixels"


@dataclass(frozen=True)
class Processors:
    """The four processor pipelines between a vector env and a policy, as `lerobot_eval.rollout` takes them."""

    pre: Any  # the policy's preprocessor
    post: Any  # the policy's postprocessor
    env_pre: Any  # the env's preprocessor, before the policy's
    env_post: Any  # the env's postprocessor, after the policy's


@dataclass
class RolloutBatch:
    """What one batch of rollouts recorded. Step `t` of sub-env `k` is valid for `t < lengths[k]`."""

    task: str
    lengths: np.ndarray  # (n_envs,) steps of each sub-env's episode
    success: np.ndarray  # (n_envs,) bool: the env reported success at some step of the episode
    parts_assembled: np.ndarray  # (n_envs,) the most parts assembled at any step of the episode
    actions: np.ndarray  # (max_steps, n_envs, action_dim): the action taken after observation t
    states: np.ndarray  # (max_steps, n_envs, state_size): `get_state()` at observation t
    vectors: dict[str, np.ndarray]  # env observation key -> (max_steps, n_envs, d) float64
    frames: dict[tuple[int, str], FrameFile]  # (sub-env, camera) -> its lengths[k] uint8 HWC frames

    def observation(self, k: int, t: int) -> dict[str, Any]:
        """Sub-env `k`'s observation at step `t`, in the env's format; its frames are `FrameRef`s."""
        obs: dict[str, Any] = {key: values[t, k] for key, values in self.vectors.items()}
        pixels = {camera: frames[t] for (env, camera), frames in self.frames.items() if env == k}
        if pixels:
            obs[PIXELS] = pixels
        return obs


class FrameFile:
    """One camera's frames of one sub-env, in an unlinked file read a frame at a time (`pread`, so they
    live in the page cache, not in the reading process). Pickled, as for the writer process, it sends
    a duplicate of its descriptor (`multiprocessing.reduction.DupFd`), never its data; the file's space
    is freed when the last process holding it closes it."""

    def __init__(self, file, shape: tuple[int, ...], count: int):
        self.file, self.shape, self.count = file, tuple(shape), count
        self.nbytes = int(np.prod(self.shape))

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, t: int) -> FrameRef:
        if not 0 <= t < self.count:
            raise IndexError(f"frame {t} of {self.count}")
        return FrameRef(self, t)

    def read(self, t: int) -> np.ndarray:
        data = os.pread(self.file.fileno(), self.nbytes, t * self.nbytes)
        return np.frombuffer(data, np.uint8).reshape(self.shape)

    def __reduce__(self):
        from multiprocessing.reduction import DupFd

        return _reopen, (DupFd(self.file.fileno()), self.shape, self.count)


def _reopen(dup, shape: tuple[int, ...], count: int) -> FrameFile:
    return FrameFile(os.fdopen(dup.detach(), "rb", buffering=0), shape, count)


@dataclass(frozen=True)
class FrameRef:
    """Frame `t` of a `FrameFile`: read from disk only when converted (`np.asarray`)."""

    source: FrameFile
    t: int

    @property
    def shape(self) -> tuple[int, ...]:
        return self.source.shape

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        frame = self.source.read(self.t)
        return frame if dtype is None else frame.astype(dtype)


class FrameFiles:
    """One append-only file of raw uint8 frames per (sub-env, camera) under `directory`."""

    def __init__(self, directory: Path):
        self.directory = directory
        self._files: dict[tuple[int, str], Any] = {}
        self._shapes: dict[str, tuple[int, ...]] = {}

    def append(self, k: int, camera: str, frame: np.ndarray) -> None:
        if (k, camera) not in self._files:
            self._files[k, camera] = (self.directory / f"env{k}-{camera}.u8").open("w+b")
            self._shapes[camera] = frame.shape
        self._files[k, camera].write(np.ascontiguousarray(frame, np.uint8).data)

    def finish(self, lengths: np.ndarray) -> dict[tuple[int, str], FrameFile]:
        """(sub-env, camera) -> its `lengths[k]` frames. The files are unlinked at once, so their space
        goes with the last `FrameFile` holding them and nothing is left behind after a crash."""
        files = {}
        for (k, camera), f in self._files.items():
            f.flush()
            os.unlink(f.name)
            files[k, camera] = FrameFile(f, self._shapes[camera], int(lengths[k]))
        self._files.clear()
        return files


def step_values(info: dict, key: str, ended: np.ndarray, default: Any) -> np.ndarray:
    """Each sub-env's `info[key]` for the step just taken. A sub-env whose episode ended has been reset
    by the vector env in the same step (LeRobot's `AutoresetMode.SAME_STEP`): its value is the one in
    `final_info`."""
    n = len(ended)
    values = np.asarray(info.get(key, np.full(n, default)))
    final = info.get("final_info", {})
    if key in final:
        values = np.where(ended, np.asarray(final[key]), values)
    return values


def policy_action(vec, policy, processors: Processors, observation: dict) -> np.ndarray:
    """The batch's next action, from the env's observation, through LeRobot's conversions and processors."""
    import torch
    from lerobot.envs.utils import preprocess_observation
    from lerobot.utils.constants import ACTION

    batch = preprocess_observation(observation)
    batch["task"] = list(vec.call("task_description"))
    batch = processors.pre(processors.env_pre(batch))
    with torch.inference_mode():
        action = policy.select_action(batch)
    action = processors.env_post({ACTION: processors.post(action)})[ACTION]
    return action.to("cpu").numpy()


class _Recorder:
    """The buffers of one batch, allocated at the first observation for `max_steps` steps."""

    def __init__(self, n_envs: int, max_steps: int, frames: FrameFiles):
        self.n_envs, self.max_steps, self.frames = n_envs, max_steps, frames
        self.vectors: dict[str, np.ndarray] = {}
        self.states: np.ndarray | None = None
        self.actions: np.ndarray | None = None

    def observe(self, t: int, observation: dict, states: tuple, live: np.ndarray) -> None:
        if self.states is None:
            self.states = np.zeros((self.max_steps, self.n_envs, len(states[0])))
            for key, value in observation.items():
                if key != PIXELS:
                    self.vectors[key] = np.zeros((self.max_steps, *np.shape(value)))
        self.states[t] = np.stack(states)
        for key, buffer in self.vectors.items():
            buffer[t] = observation[key]
        for camera, frames in observation.get(PIXELS, {}).items():
            for k in np.flatnonzero(live):
                self.frames.append(int(k), camera, frames[k])

    def act(self, t: int, action: np.ndarray) -> None:
        if self.actions is None:
            self.actions = np.zeros((self.max_steps, *action.shape), action.dtype)
        self.actions[t] = action


def run_batch(
    vec, policy, processors: Processors, seeds: list[int], frame_dir: Path, desc: str = "rollout"
) -> RolloutBatch:
    """Roll `policy` out once in every sub-env of `vec` (seeded with `seeds`) until all have ended or
    the time limit is reached. Frames are written under `frame_dir` and unlinked there at the end."""
    from lerobot.envs.utils import NEW_ROLLOUT_OPTION
    from lerobot.utils.utils import inside_slurm
    from tqdm import trange

    n = vec.num_envs
    max_steps = int(vec.call("_max_episode_steps")[0])
    policy.reset()
    observation, info = vec.reset(seed=seeds, options={NEW_ROLLOUT_OPTION: True})
    recorder = _Recorder(n, max_steps, FrameFiles(frame_dir))
    done, success = np.zeros(n, bool), np.zeros(n, bool)
    lengths = np.full(n, max_steps)
    parts = step_values(info, "parts_assembled", done, 0).astype(int)
    bar = trange(max_steps, desc=desc, leave=False, disable=inside_slurm())
    for t in bar:
        live = ~done
        recorder.observe(t, observation, vec.call("get_state"), live)
        action = policy_action(vec, policy, processors, observation)
        recorder.act(t, action)
        observation, _, terminated, truncated, info = vec.step(action)
        ended = terminated | truncated
        success |= live & step_values(info, "is_success", ended, False).astype(bool)
        parts = np.where(live, np.maximum(parts, step_values(info, "parts_assembled", ended, 0)), parts)
        lengths[live & ended] = t + 1
        done |= ended
        bar.set_postfix(running_success_rate=f"{success.mean():.1%}")
        if done.all():
            break
    bar.close()
    return RolloutBatch(
        task=vec.envs[0].unwrapped.task_description,
        lengths=lengths,
        success=success,
        parts_assembled=parts,
        actions=recorder.actions,
        states=recorder.states,
        vectors=recorder.vectors,
        frames=recorder.frames.finish(lengths),
    )
