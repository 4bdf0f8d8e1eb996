"""`juicer_dp`: JUICER's diffusion policy with ScalingUp's language conditioning, as a LeRobot policy.

It is a thin variant of LeRobot's `diffusion` policy. Reused as they are: the 1-D temporal U-Net with FiLM
(`DiffusionConditionalUnet1d`), the ResNet image encoder with resize/crop/GroupNorm/spatial softmax
(`DiffusionRgbEncoder`) and diffusers' DDPM/DDIM schedulers. Added on top:

* a frozen CLIP text tower whose pooled embedding of the `task` string, computed once per distinct
  string and cached, is standardised over the training instructions, projected and appended to the
  FiLM conditioning;
* average pooling, a per-view projection, per-image colour jitter and per-image random crops;
* DDPM training with DDIM (or DDPM) sampling, seeded per episode so rollouts are reproducible;
* optional EMA weights, updated by `lerobot-train` through `update()` and used in eval mode.
"""

import copy
import logging
import math
from collections import deque
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionConditionalResidualBlock1d,
    DiffusionConditionalUnet1d,
    DiffusionRgbEncoder,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.utils import populate_queues
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE
from lerobot.utils.import_utils import _diffusers_available, require_package
from torch import Tensor, nn

from .configuration_juicer_dp import JuicerDPConfig
from .language_juicer_dp import (
    CachedTextEncoder,
    InstructionSet,
    TextEncoderUnavailableError,
    TextStandardizer,
    dataset_instructions,
    dataset_instructions_warning,
)

# Importing the processor module registers its step, so a saved preprocessor loads wherever a
# juicer_dp policy is built (lerobot-train and lerobot-eval build the policy first).
from .processor_juicer_dp import TASK_KEY, canonical_task_list

__all__ = ["JuicerDPConfig", "JuicerDPModel", "JuicerDPPolicy", "TextEncoderUnavailableError"]

if TYPE_CHECKING or _diffusers_available:
    from diffusers.schedulers.scheduling_ddim import DDIMScheduler
    from diffusers.schedulers.scheduling_ddpm import DDPMScheduler
else:
    DDIMScheduler = None
    DDPMScheduler = None

logger = logging.getLogger(__name__)

# Frames LeRobot's sampler never starts a sample at, as a share of the dataset, above which the policy warns.
SHORT_EPISODES_WARN_FRACTION = 0.25

# ImageNet statistics: right for torchvision's pretrained weights, a harmless fixed scaling otherwise.
_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)
_LUMA = (0.299, 0.587, 0.114)


# ----------------------------------------------------------------------------------------------------
# Vision
# ----------------------------------------------------------------------------------------------------


class PerImageColorJitter(nn.Module):
    """Colour jitter with independent factors for every image of the batch.

    torchvision's `ColorJitter` draws one set of factors per call, i.e. per batch, which makes the
    augmentation far weaker than intended for batched training. Brightness, contrast and saturation are
    blends with black, the mean grey and the grey image; hue is a rotation of the chroma plane in YIQ.
    """

    def __init__(self, brightness: float, contrast: float, saturation: float, hue: float):
        super().__init__()
        self.amounts = {"brightness": brightness, "contrast": contrast, "saturation": saturation}
        self.hue = hue
        rgb_to_yiq = torch.tensor([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])
        self.register_buffer("rgb_to_yiq", rgb_to_yiq, persistent=False)
        self.register_buffer("yiq_to_rgb", torch.linalg.inv(rgb_to_yiq), persistent=False)
        self.register_buffer("luma", torch.tensor(_LUMA).view(1, 3, 1, 1), persistent=False)

    def _factor(self, x: Tensor, amount: float) -> Tensor:
        return 1 + (torch.rand(x.shape[0], 1, 1, 1, device=x.device, dtype=x.dtype) * 2 - 1) * amount

    def forward(self, x: Tensor) -> Tensor:
        """Jitters (N, 3, H, W) images with values in [0, 1]."""
        if self.amounts["brightness"]:
            x = x * self._factor(x, self.amounts["brightness"])
        if self.amounts["contrast"]:
            mean = (x * self.luma).sum(1, keepdim=True).mean((-2, -1), keepdim=True)
            x = torch.lerp(mean, x, self._factor(x, self.amounts["contrast"]))
        if self.amounts["saturation"]:
            grey = (x * self.luma).sum(1, keepdim=True)
            x = torch.lerp(grey, x, self._factor(x, self.amounts["saturation"]))
        if self.hue:
            angle = (torch.rand(x.shape[0], device=x.device, dtype=x.dtype) * 2 - 1) * self.hue * 2 * math.pi
            cos, sin = angle.cos(), angle.sin()
            rotation = torch.zeros(x.shape[0], 3, 3, device=x.device, dtype=x.dtype)
            rotation[:, 0, 0] = 1
            rotation[:, 1, 1], rotation[:, 1, 2] = cos, -sin
            rotation[:, 2, 1], rotation[:, 2, 2] = sin, cos
            matrix = self.yiq_to_rgb @ rotation @ self.rgb_to_yiq
            x = torch.einsum("nij,njhw->nihw", matrix, x)
        return x.clamp(0, 1)


class PerImageRandomCrop(nn.Module):
    """Random crop with an independent window for every image (torchvision crops a batch as one)."""

    def __init__(self, size: tuple[int, int]):
        super().__init__()
        self.size = tuple(size)

    def forward(self, x: Tensor) -> Tensor:
        n, _, height, width = x.shape
        crop_h, crop_w = self.size
        top = torch.randint(0, height - crop_h + 1, (n, 1), device=x.device)
        left = torch.randint(0, width - crop_w + 1, (n, 1), device=x.device)
        rows = (top + torch.arange(crop_h, device=x.device))[:, :, None]
        cols = (left + torch.arange(crop_w, device=x.device))[:, None, :]
        # Advanced indexing around the channel slice yields (N, crop_h, crop_w, C).
        return x[torch.arange(n, device=x.device)[:, None, None], :, rows, cols].permute(0, 3, 1, 2)


class JuicerRgbEncoder(DiffusionRgbEncoder):
    """LeRobot's diffusion image encoder with JUICER's pooling, a per-view projection and augmentations.

    The parent builds resize, crop, the torchvision ResNet (GroupNorm optional) and a spatial softmax;
    this class swaps the pooling for global average pooling when asked, projects to `image_feature_dim`,
    makes the training crop per image, and adds ImageNet normalisation and colour jitter in front.
    """

    def __init__(self, config: JuicerDPConfig):
        super().__init__(config)
        if config.image_pooling == "avg":
            pooled_dim = self.pool.nets.in_channels  # the keypoint 1x1 conv sees the backbone's channels
            self.pool = nn.AdaptiveAvgPool2d(1)
        else:
            pooled_dim = config.spatial_softmax_num_keypoints * 2
        self.feature_dim = config.image_feature_dim
        self.out = nn.Linear(pooled_dim, self.feature_dim)
        if self.do_crop and config.crop_is_random:
            self.maybe_random_crop = PerImageRandomCrop(config.crop_shape)
        amounts = (
            config.color_jitter_brightness,
            config.color_jitter_contrast,
            config.color_jitter_saturation,
            config.color_jitter_hue,
        )
        self.color_jitter = PerImageColorJitter(*amounts) if any(amounts) else None
        self.register_buffer("mean", torch.tensor(_IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        """Encodes (N, 3, H, W) images in [0, 1] into (N, image_feature_dim) features."""
        if self.training and self.color_jitter is not None:
            x = self.color_jitter(x)
        return super().forward((x - self.mean) / self.std)


# ----------------------------------------------------------------------------------------------------
# Denoiser
# ----------------------------------------------------------------------------------------------------


class ChunkCachedFiLM(nn.Sequential):
    """A U-Net block's FiLM encoder (Mish, Linear on [timestep embedding, global condition]) that reuses
    the global-condition half across the denoising steps of one chunk.

    Mish acts element-wise, so W mish([t; g]) + b = W_t mish(t) + (W_g mish(g) + b). Without autograd the
    second term is computed once per (condition, weights) and only the small timestep part per step; at
    batch 1 the FiLM weights are read from memory 8 times less, which pays for the language input. With
    autograd (training) it runs unchanged. Same children, hence the same state-dict keys, as LeRobot's.
    """

    def __init__(self, film: nn.Sequential, time_dim: int):
        super().__init__(*film)
        self.time_dim = time_dim
        self._cache: tuple | None = None  # (key, condition, its FiLM term)

    def forward(self, cond: Tensor) -> Tensor:
        if torch.is_grad_enabled():
            return super().forward(cond)
        activation, linear = self[0], self[1]
        time_part, global_part = cond[:, : self.time_dim], cond[:, self.time_dim :]
        key = (linear.weight._version, linear.bias._version, linear.weight.data_ptr())
        cache = self._cache
        if (
            cache is None
            or cache[0] != key
            or cache[1].shape != global_part.shape
            or not torch.equal(cache[1], global_part)
        ):
            term = F.linear(activation(global_part), linear.weight[:, self.time_dim :], linear.bias)
            self._cache = cache = (key, global_part.clone(), term)
        return cache[2] + F.linear(activation(time_part), linear.weight[:, : self.time_dim])


class JuicerDPModel(nn.Module):
    """All trainable parts: camera encoders, text projection and the FiLM-conditioned U-Net."""

    def __init__(self, config: JuicerDPConfig, text_hidden_size: int | None):
        super().__init__()
        self.config = config
        self.rgb_encoders = nn.ModuleList(JuicerRgbEncoder(config) for _ in config.image_features)
        per_step_dim = config.robot_state_feature.shape[0]
        per_step_dim += sum(encoder.feature_dim for encoder in self.rgb_encoders)
        if config.env_state_feature is not None:
            per_step_dim += config.env_state_feature.shape[0]
        self.text_norm = TextStandardizer(text_hidden_size) if text_hidden_size is not None else None
        self.text_proj = (
            nn.Linear(text_hidden_size, config.text_feature_dim) if text_hidden_size is not None else None
        )
        text_dim = config.text_feature_dim if self.text_proj is not None else 0
        cond_dim = per_step_dim * config.n_obs_steps + text_dim
        self.unet = DiffusionConditionalUnet1d(config, global_cond_dim=cond_dim)
        for block in self.unet.modules():
            if isinstance(block, DiffusionConditionalResidualBlock1d):
                block.cond_encoder = ChunkCachedFiLM(block.cond_encoder, config.diffusion_step_embed_dim)

        schedule = {
            "num_train_timesteps": config.num_train_timesteps,
            "beta_start": config.beta_start,
            "beta_end": config.beta_end,
            "beta_schedule": config.beta_schedule,
            "clip_sample": config.clip_sample,
            "clip_sample_range": config.clip_sample_range,
            "prediction_type": config.prediction_type,
        }
        self.train_scheduler = DDPMScheduler(**schedule)
        sampler_cls = DDIMScheduler if config.inference_scheduler == "DDIM" else DDPMScheduler
        self.sample_scheduler = sampler_cls(**schedule)

    def conditioning(self, obs: dict[str, Tensor], text_emb: Tensor | None) -> Tensor:
        """FiLM input: per-step [state, camera features..., env state] flattened, then the language part.

        Args:
            obs: `observation.state` (B, T_o, D), `observation.images` (B, T_o, N, C, H, W) when there are
                cameras, `observation.environment_state` (B, T_o, E) when configured.
            text_emb: (B, text hidden size) pooled CLIP embeddings, or None without language.
        """
        batch_size, n_steps = obs[OBS_STATE].shape[:2]
        feats = [obs[OBS_STATE]]
        if self.rgb_encoders:
            images = obs[OBS_IMAGES].flatten(0, 1)  # (B * T_o, N, C, H, W)
            feats += [
                encoder(images[:, cam]).unflatten(0, (batch_size, n_steps))
                for cam, encoder in enumerate(self.rgb_encoders)
            ]
        if self.config.env_state_feature is not None:
            feats.append(obs[OBS_ENV_STATE])
        cond = torch.cat(feats, dim=-1).flatten(1)
        if self.text_proj is not None:
            cond = torch.cat([cond, self.text_proj(self.text_norm(text_emb))], dim=-1)
        return cond

    def compute_loss(
        self, obs: dict[str, Tensor], text_emb: Tensor | None, actions: Tensor, is_pad: Tensor | None
    ) -> Tensor:
        """DDPM denoising loss on the (B, horizon, action_dim) normalised action sequence."""
        cond = self.conditioning(obs, text_emb)
        noise = torch.randn_like(actions)
        timesteps = torch.randint(
            0, self.config.num_train_timesteps, (actions.shape[0],), device=actions.device
        ).long()
        noisy = self.train_scheduler.add_noise(actions, noise, timesteps)
        pred = self.unet(noisy, timesteps, global_cond=cond)
        target = noise if self.config.prediction_type == "epsilon" else actions
        loss = F.mse_loss(pred, target, reduction="none")
        if self.config.do_mask_loss_for_padding and is_pad is not None:
            mask = (~is_pad).unsqueeze(-1).to(loss.dtype)
            return (loss * mask).sum() / (mask.sum() * loss.shape[-1]).clamp_min(1)
        return loss.mean()

    def sample(
        self,
        obs: dict[str, Tensor],
        text_emb: Tensor | None,
        noise: Tensor,
        generator: torch.Generator | None,
    ) -> Tensor:
        """Denoises `noise` (B, horizon, action_dim) into an action sequence conditioned on `obs`."""
        cond = self.conditioning(obs, text_emb)
        scheduler = self.sample_scheduler
        scheduler.set_timesteps(self.config.num_inference_steps)
        sample = noise
        for t in scheduler.timesteps:
            timestep = torch.full((sample.shape[0],), int(t), dtype=torch.long, device=sample.device)
            model_output = self.unet(sample, timestep, global_cond=cond)
            sample = scheduler.step(model_output, t, sample, generator=generator).prev_sample
        return sample


# ----------------------------------------------------------------------------------------------------
# Policy
# ----------------------------------------------------------------------------------------------------


def short_episodes_warning(config: JuicerDPConfig, dataset_meta) -> str | None:
    """The warning for a dataset whose episodes are short next to `drop_n_last_frames`, or None.

    LeRobot's training sampler starts samples only at the first `length - drop_n_last_frames` frames of an
    episode, so an episode no longer than that gives no sample and the frames after it are seen only as
    the actions of earlier starts. Warns when an episode gives no sample or when at least
    `SHORT_EPISODES_WARN_FRACTION` of all frames are never a start.
    """
    episodes = getattr(dataset_meta, "episodes", None)
    drop = config.drop_n_last_frames
    if not drop or episodes is None or "length" not in episodes.column_names:
        return None
    lengths = [int(n) for n in episodes["length"]]
    empty = sum(n <= drop for n in lengths)
    never_start = sum(min(n, drop) for n in lengths)
    total = sum(lengths)
    if not total or (not empty and never_start < SHORT_EPISODES_WARN_FRACTION * total):
        return None
    return (
        f"juicer_dp: in dataset '{getattr(dataset_meta, 'repo_id', '?')}', {empty} of {len(lengths)} episodes "
        f"are no longer than drop_n_last_frames={drop} and give no training sample, and {never_start} of "
        f"{total} frames ({100 * never_start / total:.0f} %) are never a sample's start (drop_n_last_frames "
        "defaults to horizon - n_action_steps - n_obs_steps + 1). Record longer episodes, or lower "
        "--policy.drop_n_last_frames (with --policy.do_mask_loss_for_padding=true the actions padded past "
        "an episode's end stay out of the loss)."
    )


class JuicerDPPolicy(PreTrainedPolicy):
    """Language-conditioned diffusion policy (JUICER for assembly, ScalingUp for language tasks)."""

    config_class = JuicerDPConfig
    name = "juicer_dp"

    def __init__(self, config: JuicerDPConfig, dataset_meta=None, **kwargs):
        """Builds the policy. `dataset_meta` (from `make_policy` when training) gives the instructions when
        the config has none and is read to warn about episodes too short for `drop_n_last_frames`; the
        other `kwargs` (dataset stats) are not needed."""
        require_package("diffusers", extra="diffusion")
        super().__init__(config)
        config.validate_features()
        message = short_episodes_warning(config, dataset_meta)
        if message:
            logger.warning(message)
        self.config = config
        self.text_encoder = (
            CachedTextEncoder(config.text_encoder, config.tokenizer_max_length)
            if config.use_language
            else None
        )
        text_hidden_size = self.text_encoder.hidden_size if self.text_encoder is not None else None
        self.model = JuicerDPModel(config, text_hidden_size)
        self.instructions = InstructionSet(None)
        if self.text_encoder is not None:
            self._fit_instructions(dataset_meta)
        self.ema_model: JuicerDPModel | None = None
        if config.use_ema:
            self.ema_model = copy.deepcopy(self.model).requires_grad_(False)
            self.register_buffer("ema_step", torch.zeros((), dtype=torch.long))
        self._queues: dict[str, deque] = {}
        self._generator: torch.Generator | None = None
        self.reset()

    def _fit_instructions(self, dataset_meta) -> None:
        """Fixes the instruction set (the config's, else the dataset's, then saved in the config) and fits
        the text standardisation over it; a checkpoint's saved statistics replace the fit when it loads."""
        config = self.config
        if config.instructions is None and dataset_meta is not None:
            found = dataset_instructions(dataset_meta)
            message = dataset_instructions_warning(dataset_meta, found)
            if message:
                logger.warning(message)
            config.instructions = found or None
        if config.instructions is None:
            return
        config.instructions = list(dict.fromkeys(canonical_task_list(config.instructions)))
        self.instructions = InstructionSet(config.instructions)
        if config.standardize_text:
            self.model.text_norm.fit(self.text_encoder(config.instructions, self._device))

    # ---- LeRobot interface ----

    def get_optim_params(self):
        return self.model.parameters()

    def reset(self) -> None:
        """Empties observation/action queues and re-seeds the sampling noise (call on env reset)."""
        n_obs = self.config.n_obs_steps
        self._queues = {OBS_STATE: deque(maxlen=n_obs), ACTION: deque(maxlen=self.config.n_action_steps)}
        if self.config.image_features:
            self._queues[OBS_IMAGES] = deque(maxlen=n_obs)
        if self.config.env_state_feature is not None:
            self._queues[OBS_ENV_STATE] = deque(maxlen=n_obs)
        seed = self.config.inference_seed
        self._generator = None if seed is None else torch.Generator().manual_seed(seed)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, None]:
        """Training loss on a dataset batch (observation windows of T_o, action windows of T_p)."""
        obs = self._observations(batch, with_history=True)
        if ACTION not in batch:
            raise KeyError(f"juicer_dp training needs '{ACTION}' in the batch.")
        text_emb = self._text_embeddings(batch, obs[OBS_STATE].shape[0])
        loss = self.model.compute_loss(obs, text_emb, batch[ACTION], batch.get(f"{ACTION}_is_pad"))
        return loss, None

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """Returns the (B, n_action_steps, action_dim) chunk for one observation (with or without history).

        A batch without a time dimension is treated as the current frame repeated over T_o, as the
        online queues do at the start of an episode.
        """
        obs = self._observations(batch, with_history=True)
        return self._generate(obs, batch, noise)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """Returns the next (B, action_dim) action, planning a new chunk every `n_action_steps` calls."""
        obs = self._observations(batch, with_history=False)
        self._queues = populate_queues(self._queues, obs)
        if not self._queues[ACTION]:
            history = {key: torch.stack(list(self._queues[key]), dim=1) for key in obs}
            chunk = self._generate(history, batch, noise)
            self._queues[ACTION].extend(chunk.transpose(0, 1))
        return self._queues[ACTION].popleft()

    @torch.no_grad()
    def update(self) -> None:
        """Moves the EMA weights towards the current ones; lerobot-train calls it after each optimiser step."""
        if self.ema_model is None:
            return
        step = int(self.ema_step)
        weight = 1 - min(self.config.ema_decay, (1 + step) / (10 + step))
        for ema_param, param in zip(self.ema_model.parameters(), self.model.parameters(), strict=True):
            ema_param.lerp_(param.detach(), weight)
        for ema_buffer, buffer in zip(self.ema_model.buffers(), self.model.buffers(), strict=True):
            ema_buffer.copy_(buffer)
        self.ema_step += 1

    # ---- Inputs ----

    def _observations(self, batch: dict[str, Tensor], with_history: bool) -> dict[str, Tensor]:
        """Checks the batch and gathers the model's observation tensors.

        With `with_history`, returns tensors with a time axis of length T_o (adding one by repetition if
        the batch has none); otherwise returns single frames for the online queues. Cameras are stacked
        under `observation.images` with the camera axis right before (C, H, W).
        """
        cameras = list(self.config.image_features)
        required = [OBS_STATE, *cameras]
        if self.config.env_state_feature is not None:
            required.append(OBS_ENV_STATE)
        missing = [key for key in required if key not in batch]
        if missing:
            present = sorted(key for key in batch if key.startswith("observation."))
            raise KeyError(f"juicer_dp is missing input(s) {missing} in the batch; it has {present}.")

        obs = {OBS_STATE: batch[OBS_STATE]}
        if OBS_ENV_STATE in required:
            obs[OBS_ENV_STATE] = batch[OBS_ENV_STATE]
        if cameras:
            self._check_camera_shapes(batch, cameras)
            obs[OBS_IMAGES] = torch.stack([batch[key] for key in cameras], dim=-4)
        if not with_history:
            return obs
        frame_ndim = {OBS_STATE: 2, OBS_ENV_STATE: 2, OBS_IMAGES: 5}
        n_obs = self.config.n_obs_steps
        for key, value in obs.items():
            if value.ndim == frame_ndim[key]:
                obs[key] = value.unsqueeze(1).expand(-1, n_obs, *value.shape[1:])
            elif value.shape[1] != n_obs:
                raise ValueError(f"'{key}' has {value.shape[1]} observation steps, n_obs_steps is {n_obs}.")
        return obs

    def _check_camera_shapes(self, batch: dict[str, Tensor], cameras: list[str]) -> None:
        shapes = {key: tuple(batch[key].shape[-3:]) for key in cameras}
        if len(set(shapes.values())) > 1:
            raise ValueError(f"juicer_dp needs all camera images to have the same shape, got {shapes}.")
        expected = tuple(self.config.image_features[cameras[0]].shape)
        got = shapes[cameras[0]]
        if self.config.resize_shape is None and got != expected:
            _, height, width = expected
            raise ValueError(
                f"Camera images are {got} (C, H, W) but the policy was built for {expected}: render the env "
                f"at that size (lerobot-eval --env.observation_height={height} --env.observation_width={width}) "
                f"or resize every image to it (--policy.resize_shape=[{height},{width}])."
            )

    def _text_embeddings(self, batch: dict, batch_size: int) -> Tensor | None:
        """(B, hidden) cached CLIP embeddings of the batch's instructions, or None without language."""
        if self.text_encoder is None:
            return None
        if batch.get(TASK_KEY) is None:
            raise KeyError(
                f"juicer_dp is language-conditioned (use_language=true) but the batch has no '{TASK_KEY}' "
                "string. Pass the instruction with every observation, or train with "
                "--policy.use_language=false for single-task data."
            )
        tasks = canonical_task_list(batch[TASK_KEY])
        if len(tasks) == 1 and batch_size > 1:
            tasks = tasks * batch_size
        if len(tasks) != batch_size:
            raise ValueError(f"Got {len(tasks)} '{TASK_KEY}' strings for a batch of {batch_size}.")
        self.instructions.check(tasks)
        return self.text_encoder(tasks, self._device)

    @property
    def _device(self) -> torch.device:
        return next(self.model.parameters()).device

    # ---- Sampling ----

    def _generate(self, obs: dict[str, Tensor], batch: dict, noise: Tensor | None) -> Tensor:
        model = self.ema_model if self.ema_model is not None and not self.training else self.model
        batch_size = obs[OBS_STATE].shape[0]
        weight = next(model.parameters())
        if noise is None:
            shape = (batch_size, self.config.horizon, self.config.action_feature.shape[0])
            # Drawn on the CPU so a seed gives the same actions on every device.
            noise = torch.randn(shape, generator=self._generator)
        noise = noise.to(device=weight.device, dtype=weight.dtype)
        text_emb = self._text_embeddings(batch, batch_size)
        # DDPM sampling draws step noise too; diffusers draws it on the generator's device (CPU) and moves it.
        actions = model.sample(obs, text_emb, noise, self._generator)
        start = self.config.n_obs_steps - 1
        return actions[:, start : start + self.config.n_action_steps]

    # ---- Hub ----

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """LeRobot's model card plus what a user of this checkpoint needs: inputs, text encoder, chunking."""
        tags = sorted(set(tags or []) | {"diffusion-policy", "juicer", "language-conditioned"})
        card = super().generate_model_card(
            dataset_repo_id, model_type, license, tags, cfg=cfg, dataset_meta=dataset_meta
        )
        card.text = f"{card.text}\n{self.model_card_section()}"
        return card

    def model_card_section(self) -> str:
        """Markdown describing this checkpoint's architecture and how it must be fed."""
        cfg = self.config
        cameras = ", ".join(f"`{key}`" for key in cfg.image_features) or "none (state only)"
        standardised = (
            f"standardised over the {len(cfg.instructions)} training instructions, "
            if cfg.instructions and cfg.standardize_text
            else ""
        )
        language = (
            f"frozen CLIP text encoder `{cfg.text_encoder}` (loaded from there, not stored here), pooled "
            f"embedding {standardised}projected to {cfg.text_feature_dim}; every observation needs its "
            "`task` string"
            if cfg.use_language
            else "off (single task)"
        )
        return (
            "## juicer_dp\n\n"
            "Language-conditioned diffusion policy of the `lerobot_policy_juicer` plugin (JUICER's policy "
            "for assembly, ScalingUp's for language tasks); install that package to load it.\n\n"
            f"- Cameras: {cameras}; {cfg.vision_backbone}, `{cfg.image_pooling}` pooling, "
            f"{cfg.image_feature_dim}-d per view\n"
            f"- Language: {language}\n"
            f"- U-Net down_dims {tuple(cfg.down_dims)}; T_o={cfg.n_obs_steps}, T_p={cfg.horizon}, "
            f"T_a={cfg.n_action_steps}; {cfg.inference_scheduler} with {cfg.num_inference_steps} steps"
            f"{', EMA weights' if cfg.use_ema else ''}\n"
        )
