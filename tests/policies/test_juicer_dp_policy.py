"""Behaviour of the `juicer_dp` policy module: shapes, chunking, persistence, EMA, text cache, errors."""

import pytest
import torch
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import (
    ChunkCachedFiLM,
    JuicerDPPolicy,
    PerImageColorJitter,
    PerImageRandomCrop,
)

TASKS = ("insert the peg into the hole", "screw the bulb into the socket")
FRONT, WRIST = "observation.images.front", "observation.images.wrist"  # the tiny config's cameras


def training_batch(config, batch_size=3, tasks=TASKS, seed=0):
    """A normalised training batch shaped like LeRobot's dataloader output (T_o and T_p time axes)."""
    g = torch.Generator().manual_seed(seed)
    n_obs = config.n_obs_steps
    batch = {
        key: torch.rand(batch_size, n_obs, *ft.shape, generator=g)
        for key, ft in config.image_features.items()
    }
    batch[OBS_STATE] = torch.rand(batch_size, n_obs, 6, generator=g) * 2 - 1
    if config.env_state_feature is not None:
        batch[OBS_ENV_STATE] = torch.rand(batch_size, n_obs, config.env_state_feature.shape[0], generator=g)
    batch[ACTION] = (
        torch.rand(batch_size, config.horizon, config.action_feature.shape[0], generator=g) * 2 - 1
    )
    batch[f"{ACTION}_is_pad"] = torch.zeros(batch_size, config.horizon, dtype=torch.bool)
    batch["task"] = [tasks[i % len(tasks)] for i in range(batch_size)]
    return batch


def observation(config, batch_size=2, seed=1, task=TASKS[0]):
    """One environment step's observation (no time axis), as lerobot-eval passes it to `select_action`."""
    g = torch.Generator().manual_seed(seed)
    obs = {key: torch.rand(batch_size, *ft.shape, generator=g) for key, ft in config.image_features.items()}
    obs[OBS_STATE] = torch.rand(batch_size, 6, generator=g) * 2 - 1
    obs["task"] = [task] * batch_size
    return obs


@pytest.mark.parametrize("action_dim", [6, 10], ids=["joint-6d", "end-effector-10d"])
def test_forward_backward_and_chunk_shapes(make_config, action_dim):
    config = make_config(action_dim=action_dim)
    policy = JuicerDPPolicy(config)
    assert list(config.image_features) == [FRONT, WRIST]
    assert len(policy.model.rgb_encoders) == 2  # one encoder per camera

    loss, _ = policy.forward(training_batch(config))
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    for name in ("rgb_encoders.0.backbone.0.weight", "rgb_encoders.1.out.weight", "text_proj.weight"):
        grad = policy.model.get_parameter(name).grad
        assert grad is not None and grad.abs().sum() > 0, name
    # The frozen CLIP tower is neither trained nor stored in the checkpoint.
    assert all(not p.requires_grad and p.grad is None for p in policy.text_encoder.model.parameters())
    assert not any("text_encoder" in key for key in policy.state_dict())

    policy.eval()
    chunk = policy.predict_action_chunk(observation(config, batch_size=2))
    assert chunk.shape == (2, config.n_action_steps, action_dim)
    assert chunk.abs().max() <= config.clip_sample_range


def test_select_action_returns_chunk_then_replans(make_config, monkeypatch):
    config = make_config()
    policy = JuicerDPPolicy(config).eval()
    obs = observation(config)
    expected_first_chunk = policy.predict_action_chunk(obs)  # seeded noise: the chunk select_action plans

    calls = []
    original_sample = policy.model.sample
    monkeypatch.setattr(policy.model, "sample", lambda *a, **k: calls.append(1) or original_sample(*a, **k))
    policy.reset()
    actions = [policy.select_action(obs) for _ in range(2 * config.n_action_steps + 1)]
    assert all(a.shape == (2, 6) for a in actions)
    assert len(calls) == 3  # plans at steps 0, T_a and 2 T_a
    torch.testing.assert_close(torch.stack(actions[: config.n_action_steps], dim=1), expected_first_chunk)
    assert not torch.equal(actions[config.n_action_steps - 1], actions[config.n_action_steps])


def test_history_of_two_observation_steps(make_config):
    config = make_config(n_obs_steps=2)
    policy = JuicerDPPolicy(config)
    policy.forward(training_batch(config))[0].backward()
    policy.eval()
    obs = observation(config)
    assert policy.select_action(obs).shape == (2, 6)
    # Without a history axis the frame is repeated, exactly like the online queue at an episode's start.
    policy.reset()
    queued = [policy.select_action(obs) for _ in range(config.n_action_steps)]
    policy.reset()
    torch.testing.assert_close(policy.predict_action_chunk(obs), torch.stack(queued, dim=1))


@pytest.mark.parametrize("use_ema", [False, True], ids=["weights", "ema-weights"])
def test_save_load_round_trip_gives_identical_actions(make_config, tmp_path, use_ema):
    config = make_config(use_ema=use_ema, ema_decay=0.5)
    policy = JuicerDPPolicy(config)
    optimizer = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
    for seed in range(3):
        loss, _ = policy.forward(training_batch(config, seed=seed))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        policy.update()
    policy.eval()
    policy.save_pretrained(tmp_path)
    loaded = JuicerDPPolicy.from_pretrained(tmp_path)
    assert not loaded.training and loaded.config.use_ema == use_ema

    obs = observation(config)
    for candidate in (policy, loaded):
        candidate.reset()
    original = [policy.select_action(obs) for _ in range(config.n_action_steps + 1)]
    reloaded = [loaded.select_action(obs) for _ in range(config.n_action_steps + 1)]
    for a, b in zip(original, reloaded, strict=True):
        assert torch.equal(a, b)


def test_ema_tracks_weights_and_drives_evaluation(make_config):
    # Unclipped samples: the shifted weights below would saturate a clipped clean-chunk prediction.
    config = make_config(use_ema=True, ema_decay=0.9, clip_sample=False)
    policy = JuicerDPPolicy(config)
    assert not any(p.requires_grad for p in policy.ema_model.parameters())
    assert {id(p) for p in policy.get_optim_params()}.isdisjoint(id(p) for p in policy.ema_model.parameters())

    weight = policy.model.unet.final_conv[1].weight
    ema_weight = policy.ema_model.unet.final_conv[1].weight
    start = ema_weight.detach().clone()
    with torch.no_grad():
        weight.add_(1.0)
    policy.update()  # step 0: decay min(0.9, 1/10) = 0.1, the EMA moves 90 % of the way
    torch.testing.assert_close(ema_weight, start + 0.9)
    assert int(policy.ema_step) == 1

    obs = observation(config)
    policy.eval()
    policy.reset()
    with_ema = policy.predict_action_chunk(obs)
    policy.ema_model.load_state_dict(policy.model.state_dict())
    policy.reset()
    with_weights = policy.predict_action_chunk(obs)
    assert not torch.equal(with_ema, with_weights)  # eval used the EMA copy, not the raw weights


def test_text_embeddings_are_cached_per_distinct_string(make_config):
    config = make_config(camera_keys=())
    policy = JuicerDPPolicy(config)
    encoder = policy.text_encoder
    for _ in range(3):
        policy.forward(training_batch(config, batch_size=4, tasks=(TASKS[0], TASKS[1], f"  {TASKS[0]}\n")))
    assert encoder.num_encoded == 2  # whitespace variants are the same instruction
    assert sorted(encoder.cached_tasks) == sorted(TASKS)

    # A cached embedding equals a fresh encoding of that string alone (padding does not leak in).
    alone = JuicerDPPolicy(config).text_encoder([TASKS[1]], torch.device("cpu"))
    torch.testing.assert_close(encoder([TASKS[1]], torch.device("cpu")), alone)

    # Strings first seen under lerobot-eval's inference mode stay usable for training afterwards.
    policy.eval()
    with torch.inference_mode():
        policy.predict_action_chunk(observation(config, task="a new instruction"))
    policy.train()
    batch = training_batch(config, batch_size=2, tasks=("a new instruction",))
    policy.forward(batch)[0].backward()
    assert encoder.num_encoded == 3


def test_language_off_runs_state_only_without_task(make_config):
    config = make_config(camera_keys=(), use_language=False)
    policy = JuicerDPPolicy(config)
    assert policy.text_encoder is None and policy.model.text_proj is None
    batch = training_batch(config)
    del batch["task"]
    policy.forward(batch)[0].backward()
    policy.eval()
    obs = observation(config)
    del obs["task"]
    assert policy.select_action(obs).shape == (2, 6)


def test_environment_state_is_an_input(make_config):
    from lerobot.configs import FeatureType, PolicyFeature

    config = make_config(camera_keys=())
    config.input_features[OBS_ENV_STATE] = PolicyFeature(type=FeatureType.ENV, shape=(7,))
    policy = JuicerDPPolicy(config)
    batch = training_batch(config)
    policy.forward(batch)[0].backward()
    with pytest.raises(KeyError, match="observation.environment_state"):
        policy.forward({k: v for k, v in batch.items() if k != OBS_ENV_STATE})


def test_clear_errors_for_missing_or_mismatched_inputs(make_config):
    config = make_config()
    policy = JuicerDPPolicy(config)
    batch = training_batch(config)

    with pytest.raises(KeyError, match="observation.images.wrist"):
        policy.forward({k: v for k, v in batch.items() if k != WRIST})
    with pytest.raises(KeyError, match="no 'task'.*use_language=false"):
        policy.forward({k: v for k, v in batch.items() if k != "task"})
    with pytest.raises(ValueError, match="same shape"):
        policy.forward({**batch, WRIST: torch.rand(3, 1, 3, 24, 24)})
    with pytest.raises(ValueError, match=r"built for \(3, 32, 32\)"):
        policy.forward({**batch, **{key: torch.rand(3, 1, 3, 24, 24) for key in (FRONT, WRIST)}})
    with pytest.raises(ValueError, match="2 'task' strings for a batch of 3"):
        policy.forward({**batch, "task": list(TASKS)})
    with pytest.raises(TypeError, match="string or a list of strings"):
        policy.forward({**batch, "task": [1, 2, 3]})
    with pytest.raises(ValueError, match="Empty 'task' string"):
        policy.forward({**batch, "task": ["", " ", TASKS[0]]})

    from lerobot.configs import FeatureType, PolicyFeature

    mixed = make_config()
    mixed.input_features[WRIST] = PolicyFeature(type=FeatureType.VISUAL, shape=(3, 48, 48))
    with pytest.raises(ValueError, match="All cameras must have the same shape.*wrist"):
        JuicerDPPolicy(mixed)


def test_camera_selection_and_resize(make_config):
    config = make_config(cameras=["front"], resize_shape=(24, 24), crop_ratio=0.75)
    policy = JuicerDPPolicy(config)
    assert list(config.image_features) == [FRONT]
    assert config.crop_shape == (18, 18) and len(policy.model.rgb_encoders) == 1
    batch = training_batch(make_config())  # still carries the wrist camera, which is ignored
    policy.forward(batch)[0].backward()
    with pytest.raises(ValueError, match="not among the inputs"):
        make_config(cameras=["top"]).validate_features()


def test_spatial_softmax_pooling(make_config):
    # 64 px images leave BatchNorm a 2x2 map in the encoder's dry run, so the BatchNorm path is covered too.
    config = make_config(
        image_shape=(3, 64, 64),
        image_pooling="spatial_softmax",
        spatial_softmax_num_keypoints=8,
        use_group_norm=False,
    )
    policy = JuicerDPPolicy(config)
    assert isinstance(policy.model.rgb_encoders[0].backbone[1], torch.nn.BatchNorm2d)
    assert policy.model.rgb_encoders[0].out.in_features == 16  # 8 keypoints x (x, y)
    policy.forward(training_batch(config))[0].backward()


def test_film_cache_matches_the_plain_film_and_never_goes_stale():
    torch.manual_seed(0)
    film = ChunkCachedFiLM(torch.nn.Sequential(torch.nn.Mish(), torch.nn.Linear(8 + 5, 6)), time_dim=8)
    plain = lambda cond: torch.nn.Sequential.forward(film, cond)  # noqa: E731  LeRobot's computation
    cond = torch.randn(2, 13)
    with torch.no_grad():
        first = film(cond)
        torch.testing.assert_close(first, plain(cond))
        new_time = torch.cat([torch.randn(2, 8), cond[:, 8:]], dim=1)  # next denoising step: cache hit
        torch.testing.assert_close(film(new_time), plain(new_time))
        film[1].weight.add_(0.5)  # an optimiser or EMA step in between: the cached term is recomputed
        torch.testing.assert_close(film(new_time), plain(new_time))
        other = torch.randn(2, 13)  # a new observation
        torch.testing.assert_close(film(other), plain(other))
    film(cond).sum().backward()  # with autograd it is the plain FiLM
    assert film[1].weight.grad is not None
    assert {"1.weight", "1.bias"} == set(film.state_dict())  # LeRobot's keys, checkpoints stay compatible


def test_augmentations_differ_per_image_and_only_in_training():
    torch.manual_seed(0)
    images = torch.rand(1, 3, 16, 16).expand(4, -1, -1, -1)
    jittered = PerImageColorJitter(0.3, 0.4, 0.5, 0.08)(images)
    assert jittered.shape == images.shape and jittered.min() >= 0 and jittered.max() <= 1
    assert not torch.allclose(jittered[0], jittered[1])
    assert torch.allclose(PerImageColorJitter(0, 0, 0, 0.0)(images), images)

    gradient = torch.arange(16.0).view(1, 1, 1, 16).expand(8, 3, 16, -1)
    crops = PerImageRandomCrop((12, 12))(gradient)
    assert crops.shape == (8, 3, 12, 12)
    assert len({int(c[0, 0, 0]) for c in crops}) > 1  # different windows within one batch


def test_model_card_describes_the_policy(make_config, monkeypatch):
    from huggingface_hub import ModelCard

    monkeypatch.setattr(ModelCard, "validate", lambda self, repo_type=None: None)  # Hub call, offline here
    policy = JuicerDPPolicy(make_config())
    card = policy.generate_model_card("local/juicer_tiny", "juicer_dp", None, ["so100"])
    assert {"juicer_dp", "juicer", "language-conditioned", "so100"} <= set(card.data.tags)
    assert "## juicer_dp" in card.text and "observation.images.wrist" in card.text
    assert str(policy.config.text_encoder) in card.text
