"""`juicer-harvest`: collect-and-infer, rolling a policy out in the env and keeping its successes.

    juicer-harvest --policy.path=outputs/train/.../pretrained_model --env.task=peg_in_hole \
        --dataset.num_episodes=50 --dataset.repo_id=me/peg_rollouts
"""

import logging

from lerobot.configs import parser

from lerobot_juicer.datagen.dataset.config import GenerationReport
from lerobot_juicer.datagen.harvest.harvest import HarvestConfig, run
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, run_command

logger = logging.getLogger(__name__)


@parser.wrap()
def harvest(cfg: HarvestConfig) -> GenerationReport:
    report = run(cfg)
    logger.info(report.summary("rollouts kept"))
    return report


def main() -> None:
    run_command(harvest, DATASET_RENAMES)


if __name__ == "__main__":
    main()
