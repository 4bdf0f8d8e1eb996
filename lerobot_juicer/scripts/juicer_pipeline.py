"""`juicer-pipeline`: the whole JUICER loop in one command, resumable stage by stage, with a report.

juicer-pipeline --env.task=peg_in_hole --env.robot=so100 --preset=quick --output_dir=outputs/pipeline
"""

import logging

from lerobot.configs import parser

from lerobot_juicer.pipeline.loop import PipelineConfig, run
from lerobot_juicer.scripts.parsing import run_command

logger = logging.getLogger(__name__)

RENAMES = {"task": "env.task", "robot": "env.robot"}


@parser.wrap()
def pipeline(cfg: PipelineConfig) -> dict:
    state = run(cfg)
    logger.info(
        "success: %.0f%% after round 1, %.0f%% after collect-and-infer; report at %s",
        100 * state["eval_1"]["success"],
        100 * state["eval_2"]["success"],
        state["report"]["report"],
    )
    return state


def main() -> None:
    run_command(pipeline, RENAMES)


if __name__ == "__main__":
    main()
