"""Harvesting through LeRobot's rollout: successes kept, failures dropped, sim_state recorded."""

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

from lerobot_juicer.datagen.dataset.config import DatasetConfig
from lerobot_juicer.datagen.dataset.generate import generate_for_env
from lerobot_juicer.datagen.experts.peg_waypoints import PegWaypointExpert
from lerobot_juicer.datagen.harvest.harvest import HarvestConfig, HarvestProducer, PolicyRef, load_policy
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig


class ScriptedVectorPolicy(torch.nn.Module):
    """Stands in for a trained policy: sub-env 0 follows the scripted expert (succeeds), the others hold."""

    def __init__(self, vec):
        super().__init__()
        self.vec, self.experts = vec, None

    def reset(self):
        self.experts = None

    def select_action(self, batch):
        envs = [e.unwrapped for e in self.vec.envs]
        if self.experts is None:
            self.experts = [PegWaypointExpert() for _ in envs]
            for expert, env in zip(self.experts, envs, strict=True):
                expert.reset(env, None)
        actions = [self.experts[0].act(None)]
        actions[0] = actions[0] if actions[0] is not None else envs[0].joint_positions()
        actions += [np.asarray(env.robot.home, float) for env in envs[1:]]
        return torch.tensor(np.stack(actions), dtype=torch.float32)


def test_harvest_keeps_only_successes_and_records_sim_state(tmp_path):
    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole", observation_height=32, observation_width=32, episode_seconds=9.0
    )
    source = HarvestProducer(PolicyRef("scripted"), env_cfg, batch_size=2, min_parts=0)
    vec = env_cfg.create_envs(n_envs=2)["juicer_assembly"][0]
    identity = PolicyProcessorPipeline(steps=[])
    actions_as_is = PolicyProcessorPipeline(
        steps=[], to_transition=policy_action_to_transition, to_output=transition_to_policy_action
    )
    source._loaded = (ScriptedVectorPolicy(vec), identity, actions_as_is, vec, identity, identity)
    gen = HarvestConfig(
        dataset=DatasetConfig(repo_id="local/juicer_rollouts", root=tmp_path / "rollouts", num_episodes=2),
        env=env_cfg,
        batch_size=2,
    )

    report = generate_for_env(
        gen,
        env_cfg,
        source,
        generator="juicer-harvest",
    )
    assert report.attempts == 2 and report.episodes_written == 1  # the holding env failed and was dropped
    ds = LeRobotDataset("local/juicer_rollouts", root=tmp_path / "rollouts")
    assert ds.num_episodes == 1 and ds[0]["source"] == "rollout"
    # The rollout ended on success, before the time limit, and success waits for the release: the last
    # command has the jaws open.
    assert ds.num_frames < env_cfg.max_episode_steps
    assert ds[ds.num_frames - 1]["action"][-1].item() >= 60.0 - 1e-3
    # The stored sim_state of a frame reproduces its stored joint observation.
    from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset

    env = env_from_dataset(tmp_path / "rollouts", obs_type="state")
    env.reset(seed=0)
    row = ds[40]
    env.set_state(row["sim_state"].numpy())
    np.testing.assert_allclose(env.joint_positions(), row["observation.state"].numpy(), atol=1e-3)


def test_mismatched_policy_features_are_named(tmp_path):
    from lerobot_juicer.testing.policies import save_tiny_diffusion_policy

    state_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", obs_type="state")
    save_tiny_diffusion_policy(tmp_path / "p", state_cfg)
    pixels_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", obs_type="pixels_agent_pos")
    with pytest.raises(ValueError, match="observation.environment_state"):
        load_policy(PolicyRef(str(tmp_path / "p")), pixels_cfg)


def test_unfetchable_policy_is_a_clear_error():
    with pytest.raises(RuntimeError, match="local pretrained_model folder"):
        load_policy(PolicyRef("nobody/no_such_policy"), JuicerAssemblyEnvConfig())


def _file_backed(array: np.ndarray) -> bool:
    while array is not None:
        if isinstance(array, np.memmap):
            return True
        array = array.base if isinstance(array.base, np.ndarray) else None
    return False


def test_rollout_frames_wait_on_disk_and_are_the_frames_the_env_rendered(tmp_path):
    env_cfg = JuicerAssemblyEnvConfig(
        task="peg_in_hole",
        obs_type="pixels_agent_pos",
        observation_height=32,
        observation_width=32,
        episode_seconds=1.0,
    )
    spill = tmp_path / "spill"
    source = HarvestProducer(PolicyRef("scripted"), env_cfg, batch_size=2, min_parts=0, spill_dir=spill)
    vec = env_cfg.create_envs(n_envs=2)["juicer_assembly"][0]
    identity = PolicyProcessorPipeline(steps=[])
    actions_as_is = PolicyProcessorPipeline(
        steps=[], to_transition=policy_action_to_transition, to_output=transition_to_policy_action
    )
    source._loaded = (ScriptedVectorPolicy(vec), identity, actions_as_is, vec, identity, identity)
    episodes = [source(None, seed=0, index=0), source(None, seed=0, index=1)]  # one batch of two
    assert list(spill.iterdir()) == []  # the spill files are unlinked as soon as they are mapped
    moving = episodes[0]  # sub-env 0 follows the scripted expert
    for t in (0, len(moving) // 2, len(moving) - 1):
        frame = moving.frames[t]
        assert frame.observation["pixels"]["front"].dtype == np.uint8
        assert all(_file_backed(image) for image in frame.observation["pixels"].values())
        rendered = vec.envs[0].unwrapped.render_state(frame.sim_state)
        for camera, image in frame.observation["pixels"].items():
            assert np.abs(image.astype(float) - rendered[camera]).mean() < 1.0, (t, camera)
    # The frames line up with their states: another step's state renders another picture.
    later = vec.envs[0].unwrapped.render_state(moving.frames[-1].sim_state)["wrist"]
    assert np.abs(moving.frames[0].observation["pixels"]["wrist"].astype(float) - later).mean() > 1.0
