"""Configuration, registration, shipped JSON configs and processor pipelines of `juicer_dp`."""

import json
import subprocess
import sys
from pathlib import Path

import draccus
import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.configs.train import TrainPipelineConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.processor import PolicyProcessorPipeline
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_juicer.configs import config_names, config_path
from lerobot_juicer.errors import UserError
from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy
from lerobot_juicer.policies.juicer_dp.processor_juicer_dp import JuicerTaskProcessorStep


def test_registered_and_resolved_by_lerobot_conventions(make_config):
    assert PreTrainedConfig.get_choice_class("juicer_dp") is JuicerDPConfig
    assert get_policy_class("juicer_dp") is JuicerDPPolicy
    pre, post = make_pre_post_processors(make_config())  # found as processor_juicer_dp.make_..._processors
    assert any(isinstance(step, JuicerTaskProcessorStep) for step in pre.steps)


def test_defaults_follow_the_issue():
    config = JuicerDPConfig(device="cpu")
    assert (config.n_obs_steps, config.horizon, config.n_action_steps) == (1, 32, 8)
    assert tuple(config.down_dims) == (256, 512, 1024)
    assert (config.num_train_timesteps, config.beta_schedule) == (100, "squaredcos_cap_v2")
    # Clean-chunk prediction with JUICER's learning rate and standardised text: what follows the
    # instruction within a short run (tests/policies/test_language_conditioning.py).
    assert (config.prediction_type, config.optimizer_lr, config.standardize_text) == ("sample", 1e-4, True)
    assert (config.inference_scheduler, config.num_inference_steps) == ("DDIM", 8)
    assert config.pretrained_backbone_weights is None and config.image_pooling == "avg"
    assert (config.image_feature_dim, config.text_feature_dim) == (128, 128)
    assert config.text_encoder == "openai/clip-vit-base-patch32"
    assert config.drop_n_last_frames == 32 - 8 - 1 + 1
    assert config.observation_delta_indices is None and config.action_delta_indices == list(range(32))
    # More than one observation step: the loader must stack the history.
    history = JuicerDPConfig(n_obs_steps=2)
    assert history.observation_delta_indices == [-1, 0] and history.action_delta_indices == list(
        range(-1, 31)
    )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"horizon": 20}, r"`horizon` \(20\) must be divisible by 2 \*\* len\(down_dims\) = 8"),
        ({"n_action_steps": 40}, r"`n_action_steps` \(40\) must be <= horizon"),
        ({"image_pooling": "max"}, "`image_pooling` must be one of .* got 'max'"),
        ({"pretrained_backbone_weights": "ResNet18_Weights.IMAGENET1K_V1"}, "use_group_norm=false"),
        ({"vision_backbone": "vit_b_16"}, "ResNet, got 'vit_b_16'"),
        ({"num_inference_steps": 0}, "`num_inference_steps` must be in .* got 0"),
        ({"inference_scheduler": "Euler"}, "got 'Euler'"),
        ({"color_jitter_hue": 0.7}, r"`color_jitter_hue` must be \[0, 0.5\], got 0.7"),
        ({"use_language": True, "text_encoder": ""}, "`text_encoder` must name"),
        ({"ema_decay": 1.0}, r"`ema_decay` must be in \(0, 1\), got 1.0"),
        ({"crop_ratio": 0.0}, r"`crop_ratio` must be in \(0, 1\], got 0.0"),
        ({"scheduler_max_warmup_fraction": -0.1}, "`scheduler_max_warmup_fraction` must be >= 0, got -0.1"),
    ],
)
def test_invalid_values_are_named(overrides, message):
    with pytest.raises(ValueError, match=message):
        JuicerDPConfig(device="cpu", **overrides)


@pytest.mark.parametrize(
    ("steps", "fraction", "warmup"), [(300, 0.1, 30), (100_000, 0.1, 500), (300, 1000, 500)]
)
def test_warmup_is_capped_at_a_fraction_of_the_run(steps, fraction, warmup):
    parameter = torch.nn.Parameter(torch.zeros(1))
    optimizer = torch.optim.Adam([parameter], lr=1.0)
    config = JuicerDPConfig(device="cpu", scheduler_max_warmup_fraction=fraction)
    scheduler = config.get_scheduler_preset().build(optimizer, steps)
    rates = []
    for _ in range(warmup + 1):
        rates.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        scheduler.step()
    assert rates[warmup // 2] == pytest.approx(0.5) and rates[warmup] == pytest.approx(1.0, abs=1e-3)
    assert max(rates[:warmup]) < 1.0


def test_pretrained_backbone_with_batchnorm_is_accepted():
    config = JuicerDPConfig(
        device="cpu", pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1", use_group_norm=False
    )
    assert config.pretrained_backbone_weights.endswith("IMAGENET1K_V1")


def test_config_module_imports_nothing_heavy():
    """`import lerobot_policy_juicer` runs at every LeRobot start-up: the config may only add itself."""
    code = (
        "import sys; import lerobot.configs, lerobot.optim; before = set(sys.modules); "
        "import lerobot_juicer.policies.juicer_dp.configuration_juicer_dp; "
        "print(sorted({m.split('.')[0] for m in set(sys.modules) - before}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out.strip().replace("'", '"')) == ["lerobot_juicer"]


def _parse_train_config(config_file: Path | None, args: list[str]) -> TrainPipelineConfig:
    with draccus.config_type("json"):
        return draccus.parse(TrainPipelineConfig, config_file, args=["--dataset.repo_id=local/any", *args])


@pytest.mark.parametrize("name", config_names())
def test_shipped_train_configs_parse(name):
    cfg = _parse_train_config(config_path(name), [])
    assert isinstance(cfg.policy, JuicerDPConfig) and cfg.policy.type == "juicer_dp"
    assert cfg.policy.push_to_hub is False
    if name == "juicer_dp_paper":
        assert (cfg.policy.horizon, cfg.policy.n_action_steps, tuple(cfg.policy.down_dims)) == (
            32,
            8,
            (256, 512, 1024),
        )
        assert cfg.policy.use_ema
        # JUICER's recipe for its 100k GPU steps: noise prediction at lr 1e-4, 500 warm-up steps.
        assert (cfg.policy.prediction_type, cfg.policy.optimizer_lr) == ("epsilon", 1e-4)
        assert cfg.policy.scheduler_warmup_steps * 10 <= cfg.steps  # the warm-up is not cut short
    else:
        assert cfg.policy.cameras == [] and max(cfg.policy.down_dims) <= 256  # state-only, small U-Net
        # A few thousand CPU steps: clean-chunk prediction at a high learning rate.
        assert (cfg.policy.prediction_type, cfg.policy.optimizer_lr) == ("sample", 1e-3)
        # Two loader workers overlap loading with the update (benchmarks/bench_train.py measured the step
        # 0.83x of in-process loading on 2 cores).
        assert cfg.policy.device == "cpu" and cfg.num_workers == 2


def test_quick_config_trains_what_the_quick_pipeline_preset_trains():
    """`juicer_dp_quick.json` and `juicer-pipeline --preset=quick`'s first lerobot-train give one config."""
    from lerobot_juicer.pipeline.loop import PRESETS

    quick = PRESETS["quick"]
    pipeline = _parse_train_config(
        None,
        [
            "--policy.type=juicer_dp",
            *quick.policy_args,
            f"--policy.device={quick.device}",
            "--policy.push_to_hub=false",
            f"--steps={quick.train_steps}",
            f"--batch_size={quick.batch_size}",
            f"--num_workers={quick.num_workers}",
        ],
    )
    shipped = _parse_train_config(config_path("juicer_dp_quick"), [])
    assert shipped.policy == pipeline.policy
    assert (shipped.steps, shipped.batch_size, shipped.num_workers) == (
        pipeline.steps,
        pipeline.batch_size,
        pipeline.num_workers,
    )


def test_config_names_and_unknown_name():
    assert config_names() == ["juicer_dp_cpu", "juicer_dp_paper", "juicer_dp_quick"]
    assert config_path("juicer_dp_cpu.json") == config_path("juicer_dp_cpu")
    with pytest.raises(UserError, match="no shipped config 'cpu'; choose one of: juicer_dp_cpu, "):
        config_path("cpu")


def test_processors_normalise_check_task_and_round_trip(make_config, tmp_path):
    config = make_config(camera_keys=())
    stats = {
        OBS_STATE: {"min": torch.full((6,), -10.0), "max": torch.full((6,), 10.0)},
        ACTION: {"min": torch.full((6,), -20.0), "max": torch.full((6,), 20.0)},
    }
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    frame = {OBS_STATE: torch.full((6,), 5.0), "task": "  insert the peg\n"}
    out = pre(frame)
    torch.testing.assert_close(out[OBS_STATE], torch.full((1, 6), 0.5))  # min-max to [-1, 1], batched
    assert out["task"] == ["insert the peg"]
    torch.testing.assert_close(post(torch.full((1, 6), -0.5)), torch.full((1, 6), -10.0))

    with pytest.raises(ValueError, match="no 'task' string"):
        pre({OBS_STATE: torch.zeros(6)})

    pre.save_pretrained(tmp_path)
    reloaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    assert any(isinstance(step, JuicerTaskProcessorStep) for step in reloaded.steps)
    torch.testing.assert_close(reloaded(frame)[OBS_STATE], out[OBS_STATE])

    no_language, _ = make_pre_post_processors(
        make_config(camera_keys=(), use_language=False), dataset_stats=stats
    )
    assert not any(isinstance(step, JuicerTaskProcessorStep) for step in no_language.steps)
    no_language({OBS_STATE: torch.zeros(6)})  # no task needed
