"""`juicer-harvest`: JUICER's collect-and-infer — roll a trained policy out and keep what succeeded.

Rollouts go through LeRobot's own `lerobot_eval.rollout` on a vector env (the same policy, processor
and env plumbing as `lerobot-eval`); a render callback captures each sub-env's `get_state()` after
every reset and step, so harvested episodes carry `sim_state` like every other generated episode and
can be annotated and augmented in turn. Episodes are written through the shared runner and writer
(provenance `rollout`, the policy's id and training step in the card and per-episode metadata).

    juicer-harvest --policy.path=outputs/train/x/checkpoints/last/pretrained_model --env.task=peg_in_hole \
        --dataset.num_episodes=50 --dataset.repo_id=me/peg_rollouts
"""

from __future__ import annotations

import json
import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig, GenerationReport
from lerobot_juicer.datagen.dataset.generate import generate_for_env
from lerobot_juicer.datagen.dataset.writer import WorkDir
from lerobot_juicer.datagen.recording.episode import Episode, Frame, Source
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

logger = logging.getLogger(__name__)


@dataclass
class PolicyRef:
    # A `pretrained_model` folder written by lerobot-train, or a Hub model id.
    path: str = ""
    device: str = "cpu"


@dataclass
class HarvestConfig(GenerationConfig):
    policy: PolicyRef = field(default_factory=PolicyRef)
    env: JuicerAssemblyEnvConfig = field(default_factory=JuicerAssemblyEnvConfig)
    # Rollouts run in parallel in one vector env of this size.
    batch_size: int = 8
    # Keep partial successes: episodes with at least this many parts assembled (0 = only full successes).
    min_parts_assembled: int = 0
    dataset: DatasetConfig = field(default_factory=lambda: DatasetConfig(repo_id="local/juicer_rollouts"))
    max_attempts: int = 1  # every rollout counts; a failure is not retried


def load_policy(ref: PolicyRef, env_cfg: JuicerAssemblyEnvConfig):
    """Policy and processors, after checking that the policy expects what the env produces."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.utils import env_to_policy_features
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    import lerobot_policy_juicer  # noqa: F401  (registers juicer_dp for checkpoints of it)

    try:
        cfg = PreTrainedConfig.from_pretrained(ref.path)
    except Exception as e:
        raise RuntimeError(
            f"cannot load a policy from {ref.path!r}: {e}. Offline, point --policy.path at a local "
            "pretrained_model folder."
        ) from e
    cfg.pretrained_path = Path(ref.path) if Path(ref.path).exists() else ref.path
    cfg.device = ref.device
    env_features = env_to_policy_features(env_cfg)
    mismatched = []
    for key, ft in cfg.input_features.items():
        if key not in env_features:
            mismatched.append(f"{key} (policy expects it; the env does not produce it)")
        elif tuple(env_features[key].shape) != tuple(ft.shape):
            mismatched.append(f"{key} (policy {tuple(ft.shape)} vs env {tuple(env_features[key].shape)})")
    for key, ft in cfg.output_features.items():
        if key in env_features and tuple(env_features[key].shape) != tuple(ft.shape):
            mismatched.append(f"{key} (policy {tuple(ft.shape)} vs env {tuple(env_features[key].shape)})")
    if mismatched:
        raise ValueError(
            "policy and env features do not match: "
            + "; ".join(mismatched)
            + ". Set --env.obs_type / --env.observation_height/width / --env.action_space like the "
            "training data."
        )
    policy = make_policy(cfg=cfg, env_cfg=env_cfg)
    policy.eval()
    pre, post = make_pre_post_processors(
        policy_cfg=cfg,
        pretrained_path=cfg.pretrained_path,
        preprocessor_overrides={"device_processor": {"device": ref.device}},
    )
    return policy, pre, post


def training_step(path: str) -> int | None:
    """The step of a lerobot-train checkpoint (`checkpoints/<step>/pretrained_model`), if it says."""
    p = Path(path)
    state = p.parent / "training_state" / "training_step.json"
    if state.exists():
        return int(json.loads(state.read_text())["step"])
    return int(p.parent.name) if p.parent.name.isdigit() else None


class _FrameSpill:
    """Rollout's env preprocessor, wrapped: each step's observation, seen on its way to the policy, is
    kept as the env produced it (uint8 HWC frames, float64 vectors), its frames appended to one file per
    (sub-env, camera) instead of held in memory. 8 one_leg rollouts at 224² with two cameras are 2.9 GB
    of uint8 frames (four times that as the float32 LeRobot's rollout keeps); the spill keeps memory to
    what one episode on its way to the writer takes. Everything passes on to the policy unchanged."""

    def __init__(self, inner, directory: Path):
        self.inner, self.directory = inner, directory
        self.files: dict[tuple[int, str], object] = {}
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.vectors: list[dict[str, np.ndarray]] = []  # per step: (n_envs, d) state and env state

    def __call__(self, observation):
        import torch

        for key, value in observation.items():
            if key.startswith("observation.images."):
                camera = key.rsplit(".", 1)[1]
                # Back from LeRobot's policy format (float CHW in [0, 1]): exact for frames that were uint8.
                frames = (value.permute(0, 2, 3, 1) * 255).round().to("cpu", dtype=torch.uint8).numpy()
                self.shapes[camera] = frames.shape[1:]
                for k, frame in enumerate(frames):
                    if (k, camera) not in self.files:
                        self.files[k, camera] = (self.directory / f"env{k}-{camera}.u8").open("wb")
                    self.files[k, camera].write(frame.tobytes())
        vectors = ("observation.state", "observation.environment_state")
        self.vectors.append(
            {k: observation[k].cpu().numpy().astype(np.float64) for k in vectors if k in observation}
        )
        return self.inner(observation)

    def frames(self) -> dict[tuple[int, str], np.ndarray]:
        """(sub-env, camera) → (steps, H, W, 3) frames, mapped read-only from the spill files.

        The files are unlinked at once: each map keeps its data until the last frame viewing it is gone,
        so the disk space goes with the episodes and nothing is left behind after a crash.
        """
        maps = {}
        for (k, camera), f in self.files.items():
            f.close()
            path = Path(f.name)
            maps[k, camera] = np.memmap(path, np.uint8, "r", shape=(len(self.vectors), *self.shapes[camera]))
            path.unlink()
        return maps


@dataclass
class HarvestProducer:
    """Runs rollouts in batches of `batch_size` and hands them to the runner one episode at a time.

    Frames of a batch wait on disk under `spill_dir` (a temporary folder when None) until their episode
    is handed on; only the episode going to the writer is read back into memory.
    """

    policy_ref: PolicyRef
    env_cfg: JuicerAssemblyEnvConfig
    batch_size: int
    min_parts: int
    spill_dir: Path | None = None
    _cache: dict = field(default_factory=dict, repr=False)
    _loaded: tuple | None = field(default=None, repr=False)

    def __call__(self, env, seed: int, index: int) -> Episode:
        if index not in self._cache:
            self._rollout_batch(seed, index)
        return self._cache.pop(index)

    def _rollout_batch(self, seed: int, index: int) -> None:
        import torch
        from lerobot.envs.factory import make_env_pre_post_processors
        from lerobot.scripts.lerobot_eval import rollout

        if self._loaded is None:
            policy, pre, post = load_policy(self.policy_ref, self.env_cfg)
            vec = self.env_cfg.create_envs(n_envs=self.batch_size, use_async_envs=False)
            vec = next(iter(next(iter(vec.values())).values()))
            env_pre, env_post = make_env_pre_post_processors(self.env_cfg, policy.config)
            self._loaded = (policy, pre, post, vec, env_pre, env_post)
        policy, pre, post, vec, env_pre, env_post = self._loaded
        states: list[list[np.ndarray]] = []
        infos: list[list[dict]] = []

        def capture(vector_env) -> None:
            states.append(list(vector_env.call("get_state")))
            infos.append([u.info() for u in (e.unwrapped for e in vector_env.envs)])

        seeds = [seed + k for k in range(self.batch_size)]
        if self.spill_dir is not None:
            self.spill_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="rollout-frames-", dir=self.spill_dir) as tmp:
            spill = _FrameSpill(env_pre, Path(tmp))
            policy.reset()
            with torch.no_grad():
                data = rollout(vec, policy, spill, env_post, pre, post, seeds=seeds, render_callback=capture)
            frames = spill.frames()
        task = vec.envs[0].unwrapped.task_description
        n_steps = data["action"].shape[1]
        for k in range(self.batch_size):
            done = data["done"][k].numpy()
            length = int(np.argmax(done)) + 1 if done.any() else n_steps
            success = bool(data["success"][k, :length].any())
            parts = max(i[k]["parts_assembled"] for i in infos[: length + 1])
            episode_frames = []
            for t in range(length):
                obs = _raw_observation(spill.vectors[t], frames, k, t)
                action = data["action"][k, t].numpy().astype(np.float64)
                episode_frames.append(Frame(obs, action, states[t][k], task))
            keep = success or (self.min_parts > 0 and parts >= self.min_parts)
            meta = {
                "policy": self.policy_ref.path,
                "training_step": training_step(self.policy_ref.path),
                "parts_assembled": int(parts),
                "success": success,
            }
            if not keep:
                meta["failure_reason"] = "rollout did not succeed"
            self._cache[index + k] = Episode(episode_frames, keep, Source.ROLLOUT, seeds[k], meta)


def _raw_observation(vectors: dict, frames: dict, k: int, t: int) -> dict:
    """Sub-env `k`'s observation at step `t`, in the env's format (uint8 HWC frames, float64 vectors)."""
    obs: dict = {"agent_pos": vectors["observation.state"][k]}
    # Views of the mapped frames: they are read (and copied) only when the episode is sent to the writer.
    pixels = {camera: np.asarray(m[t]) for (env, camera), m in frames.items() if env == k}
    if pixels:
        obs["pixels"] = pixels
    if "observation.environment_state" in vectors:
        obs["environment_state"] = vectors["observation.environment_state"][k]
    return obs


def run(cfg: HarvestConfig) -> GenerationReport:
    if cfg.num_workers != 1:
        raise ValueError(
            "juicer-harvest parallelises inside one vector env: use --batch_size, not --num_workers"
        )
    if cfg.batch_size <= 0:
        raise ValueError(f"--batch_size must be positive, got {cfg.batch_size}")
    cfg.batch_size = min(cfg.batch_size, cfg.dataset.num_episodes)
    load_policy(cfg.policy, cfg.env)  # fail before any work on a missing policy or mismatched features
    cfg.keep_failures = cfg.keep_failures or cfg.min_parts_assembled > 0
    # Frames wait beside the dataset's parts (the work folder's tmp/, emptied at every start).
    spill_dir = WorkDir(cfg.dataset.local_root()).tmp
    producer = HarvestProducer(cfg.policy, cfg.env, cfg.batch_size, cfg.min_parts_assembled, spill_dir)
    return generate_for_env(
        cfg,
        cfg.env,
        producer,
        generator="juicer-harvest",
        card_details={"policy": cfg.policy.path, "training_step": training_step(cfg.policy.path)},
    )
