"""Language side of `juicer_dp`: the frozen CLIP text tower with its per-string cache, the standardisation of
its embeddings over the training instructions, and the warnings about instructions it cannot serve well.

Nothing here is trained: the tower is frozen and stays out of checkpoints (it is re-loaded from
`text_encoder`); only the standardisation's two buffers are saved, with the policy's weights.
"""

import logging
from pathlib import Path

import torch
from lerobot.utils.import_utils import require_package
from torch import Tensor, nn

from lerobot_juicer.errors import UserError

from .configuration_juicer_dp import DEFAULT_TEXT_ENCODER
from .processor_juicer_dp import canonical_task

logger = logging.getLogger(__name__)

# Spread of an instruction set's embeddings, relative to their size, below which they count as one.
MIN_TEXT_SPREAD = 1e-5
# Known instructions listed in a warning about unseen ones; the rest are counted.
LISTED_INSTRUCTIONS = 12


class TextEncoderUnavailableError(UserError, OSError):
    """The CLIP text encoder named by `text_encoder` cannot be loaded (not cached and no Hub, or no folder)."""


def text_encoder_error(name_or_path: str, error: BaseException) -> str:
    """One line naming what failed to load and the three ways out: a local copy, a download, no language."""
    reason = (str(error).strip().splitlines() or [type(error).__name__])[0].strip()
    path = Path(name_or_path).expanduser()
    if path.is_dir():
        what, hub_id = f"the folder '{name_or_path}' holds no loadable CLIP text model", DEFAULT_TEXT_ENCODER
    elif path.is_absolute() or name_or_path.startswith((".", "~")):
        what, hub_id = f"the folder '{name_or_path}' does not exist", DEFAULT_TEXT_ENCODER
    else:
        what, hub_id = (
            f"'{name_or_path}' is not in the Hugging Face cache and could not be fetched",
            name_or_path,
        )
    return (
        f"juicer_dp cannot load its CLIP text encoder: {what} ({reason}). Either pass "
        "--policy.text_encoder=<local dir> (a CLIP text model saved with save_pretrained), download it once "
        f"with `hf download {hub_id}`, or train without instructions with --policy.use_language=false."
    )


class CachedTextEncoder:
    """Frozen CLIP text tower that encodes every distinct instruction once and then serves it from a cache.

    Deliberately a plain object rather than an `nn.Module`: its weights stay out of the policy's
    state dict and optimiser (they are frozen and re-loadable from `text_encoder`), and `.train()` never
    touches it. It follows the policy's device lazily. Because CLIP's text transformer is causal and
    pooled at the end-of-text token, padding does not change an embedding, so strings can be encoded in
    any grouping.
    """

    def __init__(self, name_or_path: str, max_length: int):
        require_package("transformers", extra="transformers-dep")
        from transformers import AutoTokenizer, CLIPTextModel

        try:
            self.tokenizer = AutoTokenizer.from_pretrained(name_or_path)
            self.model = CLIPTextModel.from_pretrained(name_or_path).float().eval().requires_grad_(False)
        # transformers raises OSError for a missing folder, file, repo or connection, ValueError for a
        # folder whose files make no tokenizer.
        except (OSError, ValueError) as e:
            raise TextEncoderUnavailableError(text_encoder_error(name_or_path, e)) from None
        self.max_length = min(max_length, self.model.config.max_position_embeddings)
        self.hidden_size: int = self.model.config.hidden_size
        self._cache: dict[str, Tensor] = {}
        # Number of strings actually run through CLIP (the cache's misses); tests and benchmarks read it.
        self.num_encoded = 0

    @property
    def cached_tasks(self) -> list[str]:
        return list(self._cache)

    def __call__(self, tasks: list[str], device: torch.device) -> Tensor:
        """Returns the (len(tasks), hidden_size) pooled embeddings, encoding only unseen strings."""
        missing = [task for task in dict.fromkeys(tasks) if task not in self._cache]
        if missing or self.model.device != device:
            # Leave any surrounding inference mode (lerobot-eval's) so that the weights and the cached
            # embeddings stay ordinary tensors, usable by a later training step.
            with torch.inference_mode(False), torch.no_grad():
                if self.model.device != device:
                    self.model.to(device)
                    self._cache = {task: emb.to(device) for task, emb in self._cache.items()}
                self._encode(missing, device)
        return torch.stack([self._cache[task] for task in tasks])

    def _encode(self, missing: list[str], device: torch.device) -> None:
        if not missing:
            return
        self._warn_truncated(missing)
        tokens = self.tokenizer(
            missing, padding=True, truncation=True, max_length=self.max_length, return_tensors="pt"
        ).to(device)
        pooled = self.model(**tokens).pooler_output.float()  # float32 even if encoded under autocast
        self._cache.update(zip(missing, pooled, strict=True))
        self.num_encoded += len(missing)

    def _warn_truncated(self, tasks: list[str]) -> None:
        """Warns, with its length in tokens, about each instruction the tokenizer will cut short."""
        lengths = [len(ids) for ids in self.tokenizer(tasks, verbose=False)["input_ids"]]
        limit = self.model.config.max_position_embeddings
        hint = (
            f", or raise --policy.tokenizer_max_length (at most {limit})" if self.max_length < limit else ""
        )
        for task, length in zip(tasks, lengths, strict=True):
            if length > self.max_length:
                logger.warning(
                    "juicer_dp: the instruction %r is %d tokens long, but the text encoder reads only its "
                    "first %d (tokenizer_max_length): the words after them do not condition the policy. "
                    "Shorten it%s.",
                    task,
                    length,
                    self.max_length,
                    hint,
                )


class TextStandardizer(nn.Module):
    """(embedding - mean) / scale, with the mean and spread of an instruction set's embeddings.

    The scale is one number, the root mean square per coordinate of the centred embeddings, so the
    instructions keep their relative geometry: two become exactly opposite vectors, K become centred
    vectors that sum to zero, each of unit size per coordinate on average. Until `fit` is called, and for
    a set without spread (one instruction), the scale is 1; the buffers are saved with the weights.
    """

    def __init__(self, hidden_size: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(hidden_size))
        self.register_buffer("scale", torch.ones(()))

    @torch.no_grad()
    def fit(self, embeddings: Tensor) -> None:
        """Sets the statistics from (K, hidden) embeddings, one per distinct instruction."""
        mean = embeddings.mean(dim=0)
        spread = (embeddings - mean).pow(2).mean().sqrt()
        self.mean.copy_(mean)
        self.scale.fill_(float(spread) if spread > MIN_TEXT_SPREAD * embeddings.pow(2).mean().sqrt() else 1.0)

    def forward(self, embeddings: Tensor) -> Tensor:
        return (embeddings - self.mean) / self.scale


# ----------------------------------------------------------------------------------------------------
# The instruction set
# ----------------------------------------------------------------------------------------------------


def dataset_instructions(dataset_meta) -> list[str]:
    """The dataset's distinct non-empty instructions, canonicalised, in the order of its tasks table."""
    tasks = getattr(dataset_meta, "tasks", None)
    if tasks is None:
        return []
    found = [canonical_task(str(task)) for task in tasks.index]
    return list(dict.fromkeys(task for task in found if task))


def dataset_instructions_warning(dataset_meta, instructions: list[str]) -> str | None:
    """The warning for a dataset that gives language nothing to condition on, or None."""
    name = getattr(dataset_meta, "repo_id", "?")
    if not instructions:
        return (
            f"juicer_dp is language-conditioned but dataset '{name}' has no instructions (its tasks table "
            "is empty or holds only empty strings). Record a task per episode "
            "(LeRobotDataset.add_frame(..., task=...)), or train with --policy.use_language=false."
        )
    if len(instructions) == 1:
        return (
            f"juicer_dp: dataset '{name}' has a single instruction, {instructions[0]!r}: every frame gets "
            "the same text feature, so language conditions nothing. Train with --policy.use_language=false "
            "for single-task data (no text encoder is then loaded), or add episodes of other instructions."
        )
    return None


class InstructionSet:
    """The instructions a policy was trained on; names, once each, the instructions outside them."""

    def __init__(self, known: list[str] | None):
        self.known = list(known or [])
        self._known = set(self.known)
        self._named: set[str] = set()

    def check(self, tasks: list[str]) -> None:
        """Warns about those of the (canonical) `tasks` that are unknown and not named before."""
        if not self._known:
            return
        unseen = set(tasks) - self._known - self._named
        if not unseen:
            return
        self._named |= unseen
        listed = ", ".join(repr(task) for task in self.known[:LISTED_INSTRUCTIONS])
        more = len(self.known) - LISTED_INSTRUCTIONS
        logger.warning(
            "juicer_dp was not trained on the instruction(s) %s: its actions for them are guesses. "
            "It knows %d: %s%s.",
            ", ".join(repr(task) for task in sorted(unseen)),
            len(self.known),
            listed,
            f" and {more} more" if more > 0 else "",
        )
