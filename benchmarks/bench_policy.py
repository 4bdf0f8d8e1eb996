"""Latency of `juicer_dp` against LeRobot's `diffusion` and `multi_task_dit`, side by side on this machine.

Measures, for each policy, the time to plan one action chunk (`reset()` + `select_action`, batch 1, the
deployment path at every chunk boundary) and one training step (forward, backward, Adam step; batch 8).
All encoders have their real size but random weights, built from configs, so nothing is downloaded:

* `diffusion`: the same two ResNet-18s (224 x 224, GroupNorm, spatial softmax) and U-Net (256, 512, 1024)
  as `juicer_dp`, T_o=1, T_p=32, T_a=8, DDIM with 8 steps.
* `multi_task_dit`: LeRobot's defaults (CLIP ViT-B/16 vision and text towers, 6-layer DiT), with the
  same T_o/T_p/T_a and DDIM 8 steps; its text tower runs on every call, by design.
* `juicer_dp`: its defaults (colour jitter included) except for the crop, so that every policy sees full
  224 px images, plus a ViT-B/32-sized CLIP text tower; the task's embedding is cached after the
  warm-up, so the per-call language cost is a dictionary look-up and a 512 -> 128 projection.
* `juicer_dp` variants, same weights' sizes: without language; with its default 90 % crop (random while
  training, centred when planning a chunk); with that crop and `--policy.num_inference_steps=6` (its
  training step is the crop row's, so only its chunk is timed).

Usage: `python benchmarks/bench_policy.py --repeats 3`
"""

import argparse
import os
import statistics
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.multi_task_dit.configuration_multi_task_dit import MultiTaskDiTConfig
from lerobot.policies.multi_task_dit.modeling_multi_task_dit import MultiTaskDiTPolicy
from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS, OBS_STATE
from transformers.utils import logging as transformers_logging

from lerobot_juicer.policies.juicer_dp.configuration_juicer_dp import JuicerDPConfig
from lerobot_juicer.policies.juicer_dp.modeling_juicer_dp import JuicerDPPolicy
from lerobot_juicer.testing.random_clip import save_random_clip

CAMERAS = ("observation.images.front", "observation.images.wrist")
TASK = "insert the peg into the hole"
SHARED = {"n_obs_steps": 1, "horizon": 32, "n_action_steps": 8, "num_inference_steps": 8, "device": "cpu"}
FPS = 30


def features(image_size: int) -> tuple[dict, dict]:
    inputs = {
        key: PolicyFeature(type=FeatureType.VISUAL, shape=(3, image_size, image_size)) for key in CAMERAS
    }
    inputs[OBS_STATE] = PolicyFeature(type=FeatureType.STATE, shape=(6,))
    return inputs, {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(6,))}


def make_batches(image_size: int, batch_size: int, tokens: dict | None) -> tuple[dict, dict]:
    """One observation for chunk planning and one training batch, shaped like LeRobot feeds them."""
    g = torch.Generator().manual_seed(0)
    obs = {key: torch.rand(1, 3, image_size, image_size, generator=g) for key in CAMERAS}
    obs[OBS_STATE] = torch.rand(1, 6, generator=g)
    obs["task"] = [TASK]
    train = {key: torch.rand(batch_size, 1, 3, image_size, image_size, generator=g) for key in CAMERAS}
    train[OBS_STATE] = torch.rand(batch_size, 1, 6, generator=g)
    train[ACTION] = torch.rand(batch_size, 32, 6, generator=g) * 2 - 1
    train[f"{ACTION}_is_pad"] = torch.zeros(batch_size, 32, dtype=torch.bool)
    train["task"] = [TASK] * batch_size
    if tokens is not None:  # multi_task_dit reads pre-tokenised text (its processor's job)
        obs.update({key: value[:1] for key, value in tokens.items()})
        train.update({key: value.expand(batch_size, -1) for key, value in tokens.items()})
    return obs, train


class Subject:
    """A policy under test with its inputs and its optimiser (kept, so Adam's state is warm)."""

    def __init__(self, name: str, policy, obs: dict, train: dict, time_train: bool = True):
        self.name, self.policy, self.obs, self.train = name, policy, obs, train
        self.time_train = time_train
        self.optimizer = torch.optim.Adam(policy.get_optim_params(), lr=1e-4)
        self.chunk_times: list[float] = []
        self.train_times: list[float] = []

    def time_chunk(self) -> float:
        self.policy.eval()
        self.policy.reset()  # empty action queue: the call plans a full chunk
        start = time.perf_counter()
        with torch.inference_mode():
            self.policy.select_action(dict(self.obs))
        return time.perf_counter() - start

    def time_train_step(self) -> float:
        self.policy.train()
        start = time.perf_counter()
        loss, _ = self.policy.forward(dict(self.train))
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        if hasattr(self.policy, "update"):
            self.policy.update()
        return time.perf_counter() - start


def measure(subjects: list[Subject], repeats: int, warmup: int) -> None:
    """Interleaves the policies round by round, so that load from other processes hits all of them alike."""
    for round_index in range(warmup + repeats):
        for subject in subjects:
            seconds = subject.time_chunk()
            if round_index >= warmup:
                subject.chunk_times.append(seconds)
        for subject in (s for s in subjects if s.time_train):
            seconds = subject.time_train_step()
            if round_index >= warmup:
                subject.train_times.append(seconds)
        label = "warm-up" if round_index < warmup else f"round {round_index - warmup + 1}/{repeats}"
        print(f"  {label} done", flush=True)


@contextmanager
def timed_calls(obj, name: str, record: list[float]):
    """Temporarily wraps `obj.name` so every call's duration is appended to `record`."""
    original = getattr(obj, name)
    own = name in vars(obj)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        out = original(*args, **kwargs)
        record.append(time.perf_counter() - start)
        return out

    setattr(obj, name, wrapper)
    try:
        yield
    finally:
        if own:
            setattr(obj, name, original)
        else:
            delattr(obj, name)


def juicer_breakdown(policy: JuicerDPPolicy, obs: dict, repeats: int) -> dict[str, float]:
    """Where a chunk's time goes: camera encoders + conditioning, the 8 U-Net calls, the text look-up."""
    policy.eval()
    conditioning, unet, text = [], [], []
    with (
        timed_calls(policy.model, "conditioning", conditioning),
        timed_calls(policy.model.unet, "forward", unet),
        timed_calls(policy, "_text_embeddings", text),
    ):
        for _ in range(repeats):
            policy.reset()
            with torch.inference_mode():
                policy.select_action(dict(obs))
    per_chunk = {
        "vision + state encoding": sum(conditioning) / repeats,
        f"U-Net x{policy.config.num_inference_steps}": sum(unet) / repeats,
        "language (cached embedding look-up)": sum(text) / repeats,
    }
    if policy.text_encoder is not None:
        start = time.perf_counter()
        with torch.inference_mode():
            policy.text_encoder(["a task string never seen before"], torch.device("cpu"))
        per_chunk["language, first time a task is seen (CLIP forward)"] = time.perf_counter() - start
    return per_chunk


def count(module: torch.nn.Module) -> float:
    return sum(p.numel() for p in module.parameters()) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed repetitions per measurement (median)")
    parser.add_argument("--warmup", type=int, default=1, help="untimed repetitions before timing")
    parser.add_argument("--batch-size", type=int, default=8, help="training batch size")
    parser.add_argument("--image-size", type=int, default=224, help="square camera images, two cameras")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    args = parser.parse_args()
    transformers_logging.set_verbosity_error()  # random checkpoints: skip the load reports
    if args.threads:
        torch.set_num_threads(args.threads)
    size = args.image_size
    inputs, outputs = features(size)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads; 2 cameras {size}x{size}, T_p=32, DDIM 8"
    )

    with tempfile.TemporaryDirectory() as tmp:
        text_b32 = save_random_clip(Path(tmp) / "random-clip-text-b32")
        clip_b16 = save_random_clip(
            Path(tmp) / "random-clip-vit-b16", vision_config={"patch_size": 16, "image_size": size}
        )
        from transformers import AutoTokenizer

        tokens = AutoTokenizer.from_pretrained(clip_b16)(
            [TASK], padding="max_length", max_length=77, truncation=True, return_tensors="pt"
        )
        tokens = {
            OBS_LANGUAGE_TOKENS: tokens["input_ids"],
            OBS_LANGUAGE_ATTENTION_MASK: tokens["attention_mask"].bool(),
        }

        def diffusion():
            return DiffusionPolicy(
                DiffusionConfig(
                    input_features=dict(inputs),
                    output_features=dict(outputs),
                    down_dims=(256, 512, 1024),
                    noise_scheduler_type="DDIM",
                    pretrained_backbone_weights=None,
                    use_group_norm=True,
                    **SHARED,
                )
            )

        def multi_task_dit():
            return MultiTaskDiTPolicy(
                MultiTaskDiTConfig(
                    input_features=dict(inputs),
                    output_features=dict(outputs),
                    vision_encoder_name=str(clip_b16),
                    text_encoder_name=str(clip_b16),
                    noise_scheduler_type="DDIM",
                    **SHARED,
                )
            )

        def juicer(**overrides):
            # crop_ratio=1 unless overridden: the ResNets see full 224 px images, like diffusion's
            # (juicer's default 0.9 crop would make it faster than the baseline for the wrong reason).
            fields = {"text_encoder": str(text_b32), "crop_ratio": 1.0, **SHARED, **overrides}
            return lambda: JuicerDPPolicy(
                JuicerDPConfig(input_features=dict(inputs), output_features=dict(outputs), **fields)
            )

        default_crop = JuicerDPConfig.__dataclass_fields__["crop_ratio"].default
        crop = f"{default_crop:.0%} crop"
        # name: (build, extra inputs, whether its training step is timed)
        builders = {
            "diffusion": (diffusion, None, True),
            "multi_task_dit": (multi_task_dit, tokens, True),
            "juicer_dp": (juicer(), None, True),
            "juicer_dp (use_language=false)": (juicer(use_language=False), None, True),
            f"juicer_dp ({crop})": (juicer(crop_ratio=default_crop), None, True),
            f"juicer_dp ({crop}, DDIM 6)": (
                juicer(crop_ratio=default_crop, num_inference_steps=6),
                None,
                False,
            ),
        }
        subjects = [
            Subject(name, build(), *make_batches(size, args.batch_size, extra), time_train=timed)
            for name, (build, extra, timed) in builders.items()
        ]
        load_before = os.getloadavg()[0]
        measure(subjects, args.repeats, args.warmup)
        load_after = os.getloadavg()[0]
        juicer_subject = next(subject for subject in subjects if subject.name == "juicer_dp")
        breakdown = juicer_breakdown(juicer_subject.policy, juicer_subject.obs, args.repeats)
    rows = []
    for subject in subjects:
        row = {
            "name": subject.name,
            "params": count(subject.policy),
            "chunk": statistics.median(subject.chunk_times),
            "train": statistics.median(subject.train_times) if subject.train_times else None,
        }
        text_encoder = getattr(subject.policy, "text_encoder", None)
        if isinstance(subject.policy, JuicerDPPolicy) and text_encoder is not None:
            row["frozen"] = count(text_encoder.model)
            row["breakdown"] = breakdown
        rows.append(row)
    print(f"load average (1 min) before/after timing: {load_before:.2f} / {load_after:.2f}")
    report(rows, args)


def report(rows: list[dict], args) -> None:
    base = {row["name"]: row for row in rows}
    diffusion, mt_dit = base["diffusion"], base["multi_task_dit"]
    print(
        f"\nMedian of {args.repeats} (after {args.warmup} warm-up); chunk: batch 1, train: batch {args.batch_size}"
    )
    header = (
        f"{'policy':32} {'params (M)':>16} {'chunk (ms)':>11} {'/diffusion':>11} {'/mt_dit':>8} "
        f"{'train step (s)':>15} {'/diffusion':>11} {'/mt_dit':>8}"
    )
    print(header)
    print("-" * len(header))
    for row in rows:
        params = f"{row['params']:.1f}" + (f" +{row['frozen']:.0f} frz" if "frozen" in row else "")
        if row["train"] is None:
            train = f"{'(not timed)':>15} {'':>11} {'':>8}"
        else:
            train = (
                f"{row['train']:>15.2f} {row['train'] / diffusion['train']:>11.2f} "
                f"{row['train'] / mt_dit['train']:>8.2f}"
            )
        print(
            f"{row['name']:32} {params:>16} {row['chunk'] * 1e3:>11.0f} {row['chunk'] / diffusion['chunk']:>11.2f} "
            f"{row['chunk'] / mt_dit['chunk']:>8.2f} {train}"
        )
    juicer = base["juicer_dp"]
    print("\njuicer_dp chunk breakdown (ms, per chunk):")
    for part, seconds in juicer["breakdown"].items():
        print(f"  {part:52} {seconds * 1e3:8.1f}")
    budget = SHARED["n_action_steps"] / FPS
    print(f"\nBudget at {FPS} fps with T_a={SHARED['n_action_steps']}: {budget * 1e3:.0f} ms per chunk.")
    variants = [row for row in rows if row["name"] == "juicer_dp" or "crop" in row["name"]]
    full = f"full {args.image_size} px"
    for row in variants:
        verdict = "within" if row["chunk"] <= budget else "over"
        label = full if row is juicer else row["name"].removeprefix("juicer_dp (").removesuffix(")")
        print(
            f"  juicer_dp, {label:20} {row['chunk'] * 1e3:5.0f} ms  ({row['chunk'] / juicer['chunk']:.2f} of {full}, "
            f"{verdict} budget)"
        )
    print(
        f"Targets: chunk <= 1.05x diffusion: {juicer['chunk'] / diffusion['chunk']:.2f}x; "
        f"<= 1.0x multi_task_dit: {juicer['chunk'] / mt_dit['chunk']:.2f}x; "
        f"train step {juicer['train'] / diffusion['train']:.2f}x diffusion, "
        f"{juicer['train'] / mt_dit['train']:.2f}x multi_task_dit."
    )


if __name__ == "__main__":
    main()
