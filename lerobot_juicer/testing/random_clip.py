"""Randomly initialised CLIP checkpoints that need no download, for offline tests and benchmarks.

`juicer_dp` loads its text encoder with `from_pretrained(text_encoder)`, so a directory written here can
stand in for `openai/clip-vit-base-patch32`: same architecture (or a tiny one), random weights. The
tokenizer is character-level (one token per printable character, no BPE merges), which any lower-case
ASCII instruction tokenises with; token ids stay far below CLIP's vocabulary size.
"""

import string
from pathlib import Path

import torch


def character_vocab() -> dict[str, int]:
    """CLIP-style BPE vocabulary with one entry per printable character and its end-of-word form."""
    chars = [c for c in string.printable if not c.isspace() and not c.isupper()]
    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    vocab.update({c: i + 2 for i, c in enumerate(chars)})
    vocab.update({f"{c}</w>": i + 2 + len(chars) for i, c in enumerate(chars)})
    return vocab


def save_random_clip(
    directory: str | Path,
    *,
    text_config: dict | None = None,
    vision_config: dict | None = None,
    seed: int = 0,
) -> Path:
    """Writes a random CLIP text model (or a full CLIP model when `vision_config` is given) and a tokenizer.

    Args:
        directory: Where to save; created if needed. Usable as `text_encoder` (or a LeRobot CLIP name).
        text_config: `CLIPTextConfig` overrides; the defaults are CLIP ViT-B/32's text tower (63M weights).
        vision_config: `CLIPVisionConfig` overrides; when given, a whole `CLIPModel` is written.
        seed: Seed of the random initialisation.
    """
    from transformers import (
        CLIPConfig,
        CLIPModel,
        CLIPTextConfig,
        CLIPTextModel,
        CLIPTokenizer,
        CLIPVisionConfig,
    )

    tokenizer = CLIPTokenizer(vocab=character_vocab(), merges=[])
    special = {
        "bos_token_id": tokenizer.bos_token_id,
        "eos_token_id": tokenizer.eos_token_id,
        "pad_token_id": tokenizer.pad_token_id,
    }
    text = CLIPTextConfig(**{**special, **(text_config or {})})
    torch.manual_seed(seed)
    if vision_config is None:
        model = CLIPTextModel(text)
    else:
        model = CLIPModel(
            CLIPConfig(text_config=text.to_dict(), vision_config=CLIPVisionConfig(**vision_config))
        )
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tokenizer.save_pretrained(directory)
    model.save_pretrained(directory)
    return directory
