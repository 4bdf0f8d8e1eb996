"""Randomly initialised policies saved as checkpoints, for tests and benchmarks that need one to load."""

from __future__ import annotations

from pathlib import Path


def save_random_policy(path: Path, env_cfg, config_class: type, policy_class: type, **config_fields) -> None:
    """A `policy_class` of `config_class(**config_fields)` sized for `env_cfg`'s features, randomly
    initialised with seed 0 and saved at `path` with its processors. Their min-max statistics are the
    robot's joint ranges (state and action) and ±1 for the part poses of `environment_state`."""
    import numpy as np
    import torch
    from lerobot.configs import FeatureType
    from lerobot.envs.utils import env_to_policy_features
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_juicer.envs.robot_catalog import get_robot

    torch.manual_seed(0)
    features = env_to_policy_features(env_cfg)
    cfg = config_class(
        input_features={k: v for k, v in features.items() if v.type is not FeatureType.ACTION},
        output_features={k: v for k, v in features.items() if v.type is FeatureType.ACTION},
        device="cpu",
        **config_fields,
    )
    real = get_robot(env_cfg.robot).real_ranges.astype(np.float32)
    stats = {
        "observation.state": {"min": real[:, 0], "max": real[:, 1]},
        "action": {"min": real[:, 0], "max": real[:, 1]},
    }
    if "observation.environment_state" in features:
        n = features["observation.environment_state"].shape[0]
        stats["observation.environment_state"] = {
            "min": -np.ones(n, np.float32),
            "max": np.ones(n, np.float32),
        }
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    policy_class(cfg).save_pretrained(path)
    pre.save_pretrained(path)
    post.save_pretrained(path)


def save_tiny_diffusion_policy(path: Path, env_cfg) -> None:
    """A randomly initialised LeRobot `diffusion` policy, a few thousand parameters, sized for a state-only
    env config, saved with its processors: the cheapest checkpoint LeRobot's scripts can load."""
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    save_random_policy(
        path,
        env_cfg,
        DiffusionConfig,
        DiffusionPolicy,
        n_obs_steps=1,
        horizon=8,
        n_action_steps=4,
        down_dims=(16, 32),
        num_inference_steps=2,
        diffusion_step_embed_dim=16,
    )
