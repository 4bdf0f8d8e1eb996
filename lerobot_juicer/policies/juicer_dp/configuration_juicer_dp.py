"""Configuration of `juicer_dp`, the language-conditioned diffusion policy of JUICER and ScalingUp.

This module is imported by `lerobot_policy_juicer` at start-up so that `--policy.type=juicer_dp` parses;
it must therefore stay light: only `lerobot.configs` and `lerobot.optim` are imported here, never
torchvision, transformers or diffusers (the modeling module loads those when a policy is built).

Field names follow LeRobot's `diffusion` policy wherever the meaning is the same (`n_obs_steps`,
`horizon`, `n_action_steps`, `down_dims`, `crop_shape`, ...), because the modeling module reuses
LeRobot's diffusion building blocks, which read those attributes directly.
"""

import logging
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig, DiffuserSchedulerConfig, LRSchedulerConfig
from lerobot.utils.constants import OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

IMAGE_POOLINGS = ("avg", "spatial_softmax")
BETA_SCHEDULES = ("linear", "scaled_linear", "squaredcos_cap_v2")
PREDICTION_TYPES = ("epsilon", "sample")
INFERENCE_SCHEDULERS = ("DDIM", "DDPM")
DEFAULT_TEXT_ENCODER = "openai/clip-vit-base-patch32"


@LRSchedulerConfig.register_subclass("juicer_diffuser")
@dataclass
class WarmupCappedSchedulerConfig(DiffuserSchedulerConfig):
    """diffusers' `name` schedule whose warm-up is at most `max_warmup_fraction` of the run's steps.

    A run shorter than its warm-up would otherwise never reach its learning rate; a run ten times longer
    than `num_warmup_steps` keeps the full warm-up.
    """

    max_warmup_fraction: float = 0.1

    def build(self, optimizer, num_training_steps: int):
        warmup = min(self.num_warmup_steps or 0, int(self.max_warmup_fraction * num_training_steps))
        plain = DiffuserSchedulerConfig(name=self.name, num_warmup_steps=warmup)
        return plain.build(optimizer, num_training_steps)


@PreTrainedConfig.register_subclass("juicer_dp")
@dataclass
class JuicerDPConfig(PreTrainedConfig):
    """Hyper-parameters of `juicer_dp`; sizes are JUICER's (T_o=1, T_p=32, T_a=8, DDIM 8 steps).

    Inputs are any number of `observation.images.*` cameras (all the same shape, one ResNet each),
    `observation.state`, an optional `observation.environment_state` and, unless `use_language` is off,
    the per-frame `task` string. The output is `action` (joint or end-effector, any dimension).
    """

    # ---- Temporal structure ----
    # Observation steps fed to the policy (T_o): the current one and `n_obs_steps - 1` before it.
    n_obs_steps: int = 1
    # Length of the denoised action sequence (T_p), counted from the oldest observation step.
    horizon: int = 32
    # Actions executed from each predicted chunk before planning again (T_a).
    n_action_steps: int = 8
    # Frames dropped from each episode's end when sampling training windows (less padding). None means
    # horizon - n_action_steps - n_obs_steps + 1, as in LeRobot's diffusion policy.
    drop_n_last_frames: int | None = None

    # ---- Normalisation ----
    # State and actions are min-max scaled to [-1, 1] by LeRobot's processors. Images stay in [0, 1]:
    # colour jitter needs raw colours, and the encoder applies ImageNet statistics itself.
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )

    # ---- Vision (one encoder per camera) ----
    # Cameras to use, as full keys ("observation.images.front") or short names ("front"). None uses every
    # camera of the dataset/env; [] none at all (state-only, e.g. with `observation.environment_state`).
    cameras: list[str] | None = None
    # torchvision ResNet variant used for every camera.
    vision_backbone: str = "resnet18"
    # torchvision weights to start from, e.g. "ResNet18_Weights.IMAGENET1K_V1" (downloaded once by
    # torchvision). None trains from scratch and needs no network.
    pretrained_backbone_weights: str | None = None
    # Replace BatchNorm by GroupNorm (about 16 channels per group); only for backbones trained from scratch.
    use_group_norm: bool = True
    # Feature pooling: "avg" (global average pooling, JUICER) or "spatial_softmax" (keypoints, ScalingUp).
    image_pooling: str = "avg"
    # Keypoints of the spatial softmax (ignored with "avg" pooling).
    spatial_softmax_num_keypoints: int = 32
    # Size each camera's feature is projected to.
    image_feature_dim: int = 128
    # (H, W) every image is resized to before cropping; None keeps the dataset's resolution.
    resize_shape: tuple[int, int] | None = None
    # Crop size as a fraction of the (resized) image, used when `crop_shape` is not given; 1 disables it.
    crop_ratio: float = 0.9
    # (H, W) crop: random (per image) while training, centred at inference. None: derived from crop_ratio.
    crop_shape: tuple[int, int] | None = None
    # Random crop while training (False: always centre crop).
    crop_is_random: bool = True
    # Colour jitter while training, drawn per image (0 disables each one). Brightness, contrast and
    # saturation are the maximal relative changes; hue is the maximal rotation in turns (<= 0.5).
    color_jitter_brightness: float = 0.3
    color_jitter_contrast: float = 0.4
    color_jitter_saturation: float = 0.5
    color_jitter_hue: float = 0.08

    # ---- Language ----
    # Condition on the `task` string. Turn off for single-task training: `task` is then ignored.
    use_language: bool = True
    # Frozen CLIP text tower: any Hub id or local directory that `CLIPTextModel.from_pretrained` and
    # `AutoTokenizer.from_pretrained` accept. Its weights are not stored in the policy checkpoint.
    text_encoder: str = DEFAULT_TEXT_ENCODER
    # Size the pooled text embedding is projected to.
    text_feature_dim: int = 128
    # Longer instructions are truncated to this many tokens (CLIP's context is 77).
    tokenizer_max_length: int = 77
    # Standardise the pooled text embedding over `instructions`: subtract their mean embedding and divide
    # by their spread (root mean square of the centred embeddings per coordinate). CLIP embeds
    # instructions that differ by a word nearly parallel; what is left after centring is what tells them
    # apart, at unit scale. The statistics are stored with the weights.
    standardize_text: bool = True
    # The distinct instructions the policy is trained on. Left unset, they are read from the dataset's
    # tasks table when the policy is first built for training and saved with the config; an instruction
    # outside them (e.g. an evaluation env's) is named in a warning.
    instructions: list[str] | None = None

    # ---- Denoiser: 1-D temporal U-Net with FiLM conditioning ----
    # Channels of each down-sampling stage; the horizon must be divisible by 2 ** len(down_dims).
    down_dims: tuple[int, ...] = (256, 512, 1024)
    # Temporal convolution kernel size.
    kernel_size: int = 5
    # GroupNorm groups inside the U-Net blocks.
    n_groups: int = 8
    # Size of the diffusion-timestep embedding.
    diffusion_step_embed_dim: int = 128
    # FiLM predicts a per-channel scale as well as a bias.
    use_film_scale_modulation: bool = True
    # Recompute U-Net activations in the backward pass (less memory, slower).
    gradient_checkpointing: bool = False

    # ---- Noise schedule (training: DDPM) ----
    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 0.0001
    beta_end: float = 0.02
    # What the U-Net predicts: "sample" (the clean action chunk) or "epsilon" (the noise). "sample" weighs
    # the error of the predicted chunk alike at every noise level, so the first, noisiest denoising steps,
    # which decide what the chunk does, learn to follow the instruction within a short run; "epsilon",
    # JUICER's and ScalingUp's objective for 100k-step GPU runs, is what the `juicer_dp_paper` config trains.
    prediction_type: str = "sample"
    # Clip each denoised sample to [-clip_sample_range, clip_sample_range] (actions live in [-1, 1]).
    clip_sample: bool = True
    clip_sample_range: float = 1.0

    # ---- Inference ----
    # Sampler at inference: "DDIM" (deterministic, few steps) or "DDPM".
    inference_scheduler: str = "DDIM"
    # Denoising steps per action chunk.
    num_inference_steps: int = 8
    # Seed of the sampling noise, re-applied on every `reset()`, so an episode's actions are
    # reproducible. None draws from torch's global generator.
    inference_seed: int | None = 0

    # ---- Exponential moving average of the weights ----
    # Keep EMA weights (updated after every optimiser step) and act with them in eval mode.
    use_ema: bool = False
    # Decay the EMA ramps up to: decay_t = min(ema_decay, (1 + t) / (10 + t)).
    ema_decay: float = 0.999

    # ---- Loss ----
    # Leave copy-padded actions beyond an episode's end out of the loss.
    do_mask_loss_for_padding: bool = False

    # ---- Training presets (used by lerobot-train unless overridden) ----
    optimizer_lr: float = 1e-4
    optimizer_betas: tuple[float, float] = (0.95, 0.999)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-6
    scheduler_name: str = "cosine"
    # Linear warm-up steps, but at most `scheduler_max_warmup_fraction` of the run's steps (a fraction at
    # or above scheduler_warmup_steps / steps leaves the warm-up whole, even longer than the run).
    scheduler_warmup_steps: int = 500
    scheduler_max_warmup_fraction: float = 0.1

    def __post_init__(self):
        super().__post_init__()
        self._validate_temporal()
        self._validate_vision()
        self._validate_language()
        self._validate_diffusion()
        if self.drop_n_last_frames is None:
            self.drop_n_last_frames = max(self.horizon - self.n_action_steps - self.n_obs_steps + 1, 0)
        elif self.drop_n_last_frames < 0:
            raise ValueError(f"`drop_n_last_frames` must be >= 0, got {self.drop_n_last_frames}.")

    def _validate_temporal(self) -> None:
        for name in ("n_obs_steps", "horizon", "n_action_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` must be >= 1, got {getattr(self, name)}.")
        if self.n_action_steps > self.horizon - self.n_obs_steps + 1:
            raise ValueError(
                f"`n_action_steps` ({self.n_action_steps}) must be <= horizon - n_obs_steps + 1 "
                f"({self.horizon} - {self.n_obs_steps} + 1): the chunk starts at the current observation."
            )
        if not self.down_dims or any(d < 1 for d in self.down_dims):
            raise ValueError(f"`down_dims` must be a non-empty list of positive sizes, got {self.down_dims}.")
        factor = 2 ** len(self.down_dims)
        if self.horizon % factor != 0:
            raise ValueError(
                f"`horizon` ({self.horizon}) must be divisible by 2 ** len(down_dims) = {factor} "
                f"(down_dims={tuple(self.down_dims)})."
            )
        if any(d % self.n_groups for d in self.down_dims):
            raise ValueError(f"Every `down_dims` entry must be divisible by n_groups={self.n_groups}.")

    def _validate_vision(self) -> None:
        if not self.vision_backbone.startswith("resnet"):
            raise ValueError(f"`vision_backbone` must be a torchvision ResNet, got '{self.vision_backbone}'.")
        if self.image_pooling not in IMAGE_POOLINGS:
            raise ValueError(f"`image_pooling` must be one of {IMAGE_POOLINGS}, got '{self.image_pooling}'.")
        if self.use_group_norm and self.pretrained_backbone_weights:
            raise ValueError(
                f"`use_group_norm=True` would discard the BatchNorm statistics of "
                f"'{self.pretrained_backbone_weights}'; set use_group_norm=false with pretrained weights."
            )
        for name in ("image_feature_dim", "spatial_softmax_num_keypoints"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` must be >= 1, got {getattr(self, name)}.")
        if not 0 < self.crop_ratio <= 1:
            raise ValueError(f"`crop_ratio` must be in (0, 1], got {self.crop_ratio}.")
        if self.resize_shape is not None and (len(self.resize_shape) != 2 or min(self.resize_shape) < 1):
            raise ValueError(f"`resize_shape` must be two positive sizes, got {self.resize_shape}.")
        if self.crop_shape is not None and (len(self.crop_shape) != 2 or min(self.crop_shape) < 1):
            raise ValueError(f"`crop_shape` must be two positive sizes, got {self.crop_shape}.")
        for name in ("brightness", "contrast", "saturation", "hue"):
            value = getattr(self, f"color_jitter_{name}")
            if value < 0 or (name == "hue" and value > 0.5):
                bound = "[0, 0.5]" if name == "hue" else ">= 0"
                raise ValueError(f"`color_jitter_{name}` must be {bound}, got {value}.")

    def _validate_language(self) -> None:
        if self.use_language and not self.text_encoder:
            raise ValueError("`text_encoder` must name a Hub id or local path when `use_language` is on.")
        if self.text_feature_dim < 1:
            raise ValueError(f"`text_feature_dim` must be >= 1, got {self.text_feature_dim}.")
        if self.tokenizer_max_length < 2:
            raise ValueError(f"`tokenizer_max_length` must be >= 2, got {self.tokenizer_max_length}.")

    def _validate_diffusion(self) -> None:
        if self.beta_schedule not in BETA_SCHEDULES:
            raise ValueError(f"`beta_schedule` must be one of {BETA_SCHEDULES}, got '{self.beta_schedule}'.")
        if self.prediction_type not in PREDICTION_TYPES:
            raise ValueError(
                f"`prediction_type` must be one of {PREDICTION_TYPES}, got '{self.prediction_type}'."
            )
        if self.inference_scheduler not in INFERENCE_SCHEDULERS:
            raise ValueError(
                f"`inference_scheduler` must be one of {INFERENCE_SCHEDULERS}, got '{self.inference_scheduler}'."
            )
        if self.num_train_timesteps < 1:
            raise ValueError(f"`num_train_timesteps` must be >= 1, got {self.num_train_timesteps}.")
        if not 1 <= self.num_inference_steps <= self.num_train_timesteps:
            raise ValueError(
                f"`num_inference_steps` must be in [1, num_train_timesteps={self.num_train_timesteps}], "
                f"got {self.num_inference_steps}."
            )
        if not 0 < self.ema_decay < 1:
            raise ValueError(f"`ema_decay` must be in (0, 1), got {self.ema_decay}.")
        if not self.scheduler_max_warmup_fraction >= 0:
            raise ValueError(
                f"`scheduler_max_warmup_fraction` must be >= 0, got {self.scheduler_max_warmup_fraction}."
            )

    # ---- LeRobot interface ----

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay,
        )

    def get_scheduler_preset(self) -> WarmupCappedSchedulerConfig:
        return WarmupCappedSchedulerConfig(
            name=self.scheduler_name,
            num_warmup_steps=self.scheduler_warmup_steps,
            max_warmup_fraction=self.scheduler_max_warmup_fraction,
        )

    def validate_features(self) -> None:
        """Checks the dataset/env features once they are known (called when the policy is built).

        Also drops the cameras not listed in `cameras`, so that the saved config, the processors and the
        model all agree on the inputs.
        """
        self._select_cameras()
        if self.robot_state_feature is None:
            raise ValueError(f"juicer_dp needs '{OBS_STATE}' among its input features.")
        if self.action_feature is None:
            raise ValueError("juicer_dp needs an 'action' output feature.")
        unsupported = [
            key
            for key, ft in (self.input_features or {}).items()
            if ft.type is FeatureType.STATE and key != OBS_STATE
        ]
        if unsupported:
            raise ValueError(
                f"juicer_dp reads only '{OBS_STATE}' as state; unsupported inputs: {unsupported}."
            )
        images = self.image_features
        if not images and self.env_state_feature is None:
            logging.warning(
                "juicer_dp has neither a camera nor '%s': it sees only the robot's own state.", OBS_ENV_STATE
            )
        if images:
            first_key, first = next(iter(images.items()))
            for key, ft in images.items():
                if tuple(ft.shape) != tuple(first.shape):
                    raise ValueError(
                        f"All cameras must have the same shape: '{key}' is {tuple(ft.shape)} but "
                        f"'{first_key}' is {tuple(first.shape)}. Record every camera at one resolution."
                    )
            available = tuple(self.resize_shape or first.shape[1:])
            if self.crop_shape is None and self.crop_ratio < 1:
                self.crop_shape = tuple(int(size * self.crop_ratio) for size in available)
            crop = self.crop_shape
            if crop is not None and (crop[0] > available[0] or crop[1] > available[1]):
                raise ValueError(f"`crop_shape` {tuple(crop)} does not fit the {available} images.")

    def _select_cameras(self) -> None:
        if self.cameras is None or not self.input_features:
            return
        wanted = {key if key.startswith(f"{OBS_IMAGES}.") else f"{OBS_IMAGES}.{key}" for key in self.cameras}
        unknown = wanted - set(self.image_features)
        if unknown:
            raise ValueError(
                f"`cameras` names {sorted(unknown)}, which are not among the inputs {sorted(self.image_features)}."
            )
        self.input_features = {
            key: ft
            for key, ft in self.input_features.items()
            if ft.type is not FeatureType.VISUAL or key in wanted
        }

    @property
    def observation_delta_indices(self) -> list[int] | None:
        """None for a single observation step (JUICER's T_o = 1): the loader then reads each observation
        as the sample's own frame instead of running a timestamp query per key, which is most of what
        LeRobotDataset spends per sample (about half of it, measured on a state-only dataset); the model
        adds the step axis itself."""
        if self.n_obs_steps == 1:
            return None
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        return None
