"""The policy must follow the instruction: a test that fails whenever the `task` string is ignored."""

import pytest
import torch
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy

TASK_UP, TASK_DOWN = "raise the gripper", "lower the gripper"
TARGET = 0.7  # normalised action of TASK_UP; TASK_DOWN's is -TARGET


def _two_task_batch(generator: torch.Generator, batch_size: int, horizon: int) -> dict:
    """Random states shared by both tasks; the action sequence depends on the task string only."""
    up = torch.rand(batch_size, generator=generator) < 0.5
    actions = torch.where(up, TARGET, -TARGET).view(-1, 1, 1).expand(-1, horizon, 6).clone()
    return {
        OBS_STATE: torch.randn(batch_size, 1, 6, generator=generator),
        ACTION: actions,
        "task": [TASK_UP if u else TASK_DOWN for u in up.tolist()],
    }


# Both objectives condition the U-Net identically; "sample" converges in fewer steps, so its bound is tighter.
# objective: (config overrides, training steps, learning rate, per-state separation, error bound)
CASES = {
    "sample": ({"prediction_type": "sample"}, 300, 1e-3, 1.0, 0.35),
    "epsilon": (
        {"prediction_type": "epsilon", "down_dims": (32, 64), "n_groups": 8, "diffusion_step_embed_dim": 32},
        500,
        3e-3,
        0.3,
        0.8,
    ),
}


@pytest.mark.parametrize("objective", list(CASES))
def test_actions_separate_by_task(make_config, objective):
    overrides, steps, lr, separation, tolerance = CASES[objective]
    torch.manual_seed(0)
    config = make_config(camera_keys=(), num_train_timesteps=50, num_inference_steps=8, **overrides)
    policy = JuicerDPPolicy(config)
    optimizer = torch.optim.Adam(policy.get_optim_params(), lr=lr)
    generator = torch.Generator().manual_seed(0)
    for _ in range(steps):
        loss, _ = policy.forward(_two_task_batch(generator, 32, config.horizon))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert policy.text_encoder.num_encoded == 2  # each instruction went through CLIP exactly once

    policy.eval()
    states = torch.randn(16, 6, generator=generator)
    chunks = {}
    for task in (TASK_UP, TASK_DOWN):
        policy.reset()  # same seed, hence the same initial noise, for both tasks
        chunks[task] = policy.predict_action_chunk({OBS_STATE: states, "task": [task] * len(states)})
    # With identical states and identical noise, only the instruction can move the actions apart: a policy
    # that ignored it would return the very same chunk for both tasks.
    up, down = chunks[TASK_UP].mean(dim=(1, 2)), chunks[TASK_DOWN].mean(dim=(1, 2))
    assert (up - down > separation).all(), (up, down)
    assert (up - TARGET).abs().max() < tolerance, up
    assert (down + TARGET).abs().max() < tolerance, down
