"""Pre- and post-processing pipelines of `juicer_dp` (found by LeRobot through its naming convention).

The pipelines are LeRobot's defaults (rename, batch, device, min-max normalisation of state and action)
plus one small step that checks and canonicalises the `task` strings. Tokenisation and text encoding are
deliberately *not* done here: the policy encodes each distinct string once with the frozen CLIP tower and
caches the embedding, so sending plain strings through the pipeline costs nothing per step.
"""

from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import (
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from .configuration_juicer_dp import JuicerDPConfig

TASK_KEY = "task"


def canonical_task(task: str) -> str:
    """`task` with whitespace runs collapsed to one space and no leading or trailing whitespace."""
    return " ".join(task.split())


def canonical_task_list(task: Any) -> list[str]:
    """Returns the batch's instructions as a list of strings with whitespace runs collapsed.

    Collapsing whitespace means "insert  the peg\\n" and "insert the peg" share one cached embedding
    and one meaning, whichever of dataset, env or user typed them.

    Raises:
        TypeError: if `task` is neither a string nor a sequence of strings.
        ValueError: if an instruction is empty, e.g. lerobot-eval's fallback when the env has no task text.
    """
    if isinstance(task, str):
        task = [task]
    if not isinstance(task, list | tuple) or not all(isinstance(t, str) for t in task):
        raise TypeError(
            f"`{TASK_KEY}` must be a string or a list of strings, got {type(task).__name__}: {task!r}"
        )
    tasks = [canonical_task(t) for t in task]
    if not all(tasks):
        raise ValueError(
            f"Empty '{TASK_KEY}' string in {list(task)!r}: a language-conditioned policy needs the instruction "
            "(lerobot-eval sends '' when the env exposes neither `task_description` nor `task`)."
        )
    return tasks


@ProcessorStepRegistry.register(name="juicer_dp_task_processor")
@dataclass
class JuicerTaskProcessorStep(ProcessorStep):
    """Fails early, with a clear message, when a language-conditioned batch lacks its `task` string.

    Attributes:
        task_key: Key of the instruction in the transition's complementary data.
    """

    task_key: str = TASK_KEY

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        data = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        if data.get(self.task_key) is None:
            raise ValueError(
                f"juicer_dp is language-conditioned but the batch has no '{self.task_key}' string. Record a "
                "task per frame (LeRobotDataset.add_frame(..., task=...)), let the env report one, or train "
                "with --policy.use_language=false for single-task data."
            )
        new_transition = dict(transition)
        new_transition[TransitionKey.COMPLEMENTARY_DATA] = {
            **data,
            self.task_key: canonical_task_list(data[self.task_key]),
        }
        return new_transition

    def get_config(self) -> dict[str, Any]:
        return {"task_key": self.task_key}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def make_juicer_dp_pre_post_processors(
    config: JuicerDPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Builds the pipelines: rename -> batch -> task check -> device -> normalise; unnormalise -> cpu.

    Args:
        config: The policy configuration (features, normalisation mapping, device, language switch).
        dataset_stats: Per-feature statistics for min-max scaling; None leaves them to be loaded later.
    """
    steps = make_default_policy_processor_steps(config, dataset_stats)
    input_steps: list[ProcessorStep] = [steps.rename_observations, steps.add_batch_dim]
    if config.use_language:
        input_steps.append(JuicerTaskProcessorStep())
    input_steps += [steps.to_device, steps.normalize]
    return make_policy_processor_pipelines(
        input_steps=input_steps, output_steps=[steps.unnormalize, steps.to_cpu]
    )
