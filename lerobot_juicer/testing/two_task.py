"""A two-task check of language conditioning: the actions depend on the instruction and on nothing else.

Both tasks share one observation distribution; task A's action is +`TARGET` in every dimension, task B's
is -`TARGET`. The two instructions differ by one word, and the random CLIP written here embeds them
nearly parallel (cosine about 0.99), as CLIP does with the drawer domain's instructions. A policy that
follows language returns per-task mean actions near ±`TARGET`; one that ignores it returns the same
actions for both.
"""

from __future__ import annotations

from pathlib import Path

TASK_A = "move the crayon box into the top drawer"
TASK_B = "move the crayon box into the middle drawer"
TARGET = 0.75  # task A's action in every dimension; task B's is -TARGET
STATE_DIM = 6
ACTION_DIM = 6


def write_parallel_clip(directory: str | Path, seed: int = 0) -> Path:
    """A random 8-layer, 64-wide CLIP text tower: deep enough that one-word edits barely move the
    pooled embedding (cosine of `TASK_A` and `TASK_B` about 0.99)."""
    from lerobot_juicer.testing.random_clip import character_vocab, save_random_clip

    config = {
        "vocab_size": len(character_vocab()),
        "hidden_size": 64,
        "intermediate_size": 128,
        "num_hidden_layers": 8,
        "num_attention_heads": 2,
        "max_position_embeddings": 77,
    }
    return save_random_clip(directory, text_config=config, seed=seed)


def write_two_task_dataset(
    root: str | Path,
    repo_id: str = "local/two_task",
    episodes_per_task: int = 4,
    frames_per_episode: int = 100,
    seed: int = 0,
):
    """Writes the two-task LeRobot dataset (state only, no images) with LeRobot's writer.

    States are uniform in [-1, 1] for both tasks; episodes alternate between `TASK_A` and `TASK_B`.
    """
    import numpy as np
    from lerobot.datasets import LeRobotDataset

    names = [f"joint_{i}" for i in range(STATE_DIM)]
    features = {
        "observation.state": {"dtype": "float32", "shape": (STATE_DIM,), "names": names},
        "action": {"dtype": "float32", "shape": (ACTION_DIM,), "names": names},
    }
    dataset = LeRobotDataset.create(repo_id=repo_id, fps=10, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(seed)
    for episode in range(2 * episodes_per_task):
        task, sign = (TASK_A, 1.0) if episode % 2 == 0 else (TASK_B, -1.0)
        action = np.full(ACTION_DIM, sign * TARGET, dtype=np.float32)
        for _ in range(frames_per_episode):
            state = rng.uniform(-1, 1, STATE_DIM).astype(np.float32)
            dataset.add_frame({"observation.state": state, "action": action, "task": task})
        dataset.save_episode()
    dataset.finalize()
    return dataset


def per_task_mean_actions(checkpoint: str | Path, n_states: int = 16, seed: int = 0) -> dict[str, float]:
    """Loads a `pretrained_model` folder as lerobot-eval does and returns, per task, the mean action
    (over `n_states` random states, every step of the chunk and every dimension) in dataset units.

    Both tasks see the very same states and, the sampling seed being re-applied by `reset()`, the very
    same initial noise: only the instruction differs.
    """
    import torch
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    import lerobot_juicer.policies.juicer_dp  # noqa: F401  (registers the juicer_dp config)

    config = PreTrainedConfig.from_pretrained(checkpoint)
    policy = get_policy_class(config.type).from_pretrained(checkpoint, config=config).eval()
    preprocessor, postprocessor = make_pre_post_processors(config, pretrained_path=str(checkpoint))
    generator = torch.Generator().manual_seed(seed)
    states = torch.rand(n_states, STATE_DIM, generator=generator) * 2 - 1
    means = {}
    for task in (TASK_A, TASK_B):
        policy.reset()
        batch = preprocessor({"observation.state": states, "task": [task] * n_states})
        with torch.no_grad():
            chunk = policy.predict_action_chunk(batch)
        means[task] = float(postprocessor(chunk).mean())
    return means
