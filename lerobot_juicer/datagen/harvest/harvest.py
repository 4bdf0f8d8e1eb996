"""`juicer-harvest`: JUICER's collect-and-infer — roll a trained policy out and keep what succeeded.

Rollouts run a batch at a time on a vector env through LeRobot's policy, processor and env plumbing
(`rollout.run_batch`, step by step as `lerobot-eval` does). Each sub-env's `get_state()` is recorded
before every action, so harvested episodes carry `sim_state` like every other generated episode and
can be annotated and augmented in turn. Episodes are written through the shared runner and writer
(provenance `rollout`, the policy's id and training step in the card and per-episode metadata); their
frames go from disk to the writer one at a time.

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
from lerobot_juicer.datagen.harvest.rollout import Processors, RolloutBatch, run_batch
from lerobot_juicer.datagen.recording.episode import Episode, Frame, Source
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig
from lerobot_juicer.seeding import POLICY_SAMPLING, purpose_torch_seed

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

    def __post_init__(self):
        super().__post_init__()
        self.env.single_task()  # one task's dataset per run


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


@dataclass
class HarvestProducer:
    """Runs rollouts in batches of `batch_size` and hands them to the runner one episode at a time.

    Frames of a batch wait on disk under `spill_dir` (a temporary folder when None), unlinked, until the
    writer reads them one at a time; memory holds each episode's vectors, states and actions only.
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

    def _load(self) -> tuple:
        """(policy, preprocessor, postprocessor, vector env, env preprocessor, env postprocessor)."""
        if self._loaded is None:
            from lerobot.envs.factory import make_env_pre_post_processors
            from lerobot.envs.utils import check_env_attributes_and_types

            policy, pre, post = load_policy(self.policy_ref, self.env_cfg)
            vec = self.env_cfg.create_envs(n_envs=self.batch_size, use_async_envs=False)
            vec = next(iter(next(iter(vec.values())).values()))
            check_env_attributes_and_types(vec)
            env_pre, env_post = make_env_pre_post_processors(self.env_cfg, policy.config)
            self._loaded = (policy, pre, post, vec, env_pre, env_post)
        return self._loaded

    def _rollout_batch(self, seed: int, index: int) -> None:
        import torch

        policy, pre, post, vec, env_pre, env_post = self._load()
        seeds = [seed + k for k in range(self.batch_size)]
        if self.spill_dir is not None:
            self.spill_dir.mkdir(parents=True, exist_ok=True)
        processors = Processors(pre, post, env_pre, env_post)
        # The policy's sampling noise is the batch's own, not whatever this process drew before: a
        # seed gives the same rollouts in any process, any worker order, with or without Ray.
        torch.manual_seed(purpose_torch_seed(seed, POLICY_SAMPLING))
        with (
            tempfile.TemporaryDirectory(prefix="rollout-frames-", dir=self.spill_dir) as tmp,
            torch.no_grad(),
        ):
            batch = run_batch(vec, policy, processors, seeds, Path(tmp))
        for k in range(self.batch_size):
            self._cache[index + k] = self._episode(batch, k, seeds[k])

    def _episode(self, batch: RolloutBatch, k: int, seed: int) -> Episode:
        frames = [
            Frame(
                batch.observation(k, t),
                batch.actions[t, k].astype(np.float64),
                batch.states[t, k],
                batch.task,
            )
            for t in range(int(batch.lengths[k]))
        ]
        success, parts = bool(batch.success[k]), int(batch.parts_assembled[k])
        keep = success or (self.min_parts > 0 and parts >= self.min_parts)
        meta = {
            "policy": self.policy_ref.path,
            "training_step": training_step(self.policy_ref.path),
            "parts_assembled": parts,
            "success": success,
        }
        if not keep:
            meta["failure_reason"] = "rollout did not succeed"
        return Episode(frames, keep, Source.ROLLOUT, seed, meta)


def run(cfg: HarvestConfig) -> GenerationReport:
    if cfg.num_workers != 1:
        raise ValueError(
            "juicer-harvest parallelises inside one vector env: use --batch_size, not --num_workers"
        )
    if cfg.batch_size <= 0:
        raise ValueError(f"--batch_size must be positive, got {cfg.batch_size}")
    cfg.batch_size = min(cfg.batch_size, cfg.dataset.num_episodes)
    # On Ray, a task rolls out one vector env's batch: the seeds of its consecutive episodes, as here.
    cfg.ray.episodes_per_task = cfg.batch_size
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
