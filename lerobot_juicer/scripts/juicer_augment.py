"""`juicer-augment`: JUICER's backward trajectory augmentation of annotated demonstrations.

    juicer-augment --input.repo_id=me/peg_demos --input.root=data/peg_demos \
        --dataset.num_episodes=100 --dataset.repo_id=me/peg_aug
"""

import logging

from lerobot.configs import parser

from lerobot_juicer.datagen.augmentation.augment import AugmentConfig, run
from lerobot_juicer.datagen.dataset.config import GenerationReport
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, run_command

logger = logging.getLogger(__name__)

RENAMES = {**DATASET_RENAMES, "source": "input.repo_id (a Hub id) or --input.root (a local folder)"}


@parser.wrap()
def augment(cfg: AugmentConfig) -> GenerationReport:
    report = run(cfg)
    logger.info(report.summary("augmented episodes"))
    return report


def main() -> None:
    run_command(augment, RENAMES)


if __name__ == "__main__":
    main()
