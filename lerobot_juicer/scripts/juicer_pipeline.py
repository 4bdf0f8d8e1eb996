"""`juicer-pipeline`: a recipe's whole loop in one command, resumable stage by stage, with a report.

juicer-pipeline --env.task=peg_in_hole --env.robot=so100 --preset=quick --output_dir=outputs/pipeline
juicer-pipeline --recipe=multitask --env.task=one_leg,round_table,lamp --preset=quick
juicer-pipeline --recipe=scalingup --env.task=drawer --preset=quick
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
    logger.info("%s", cfg.recipe_spec().summary(state))
    return state


def main() -> None:
    run_command(pipeline, RENAMES)


if __name__ == "__main__":
    main()
