"""`juicer-demos`: demonstrations for a task, by a scripted expert or by teleoperation, as a dataset.

juicer-demos --env.task=one_leg --env.robot=so100 --dataset.num_episodes=10 --dataset.repo_id=me/one_leg_demos
juicer-demos --env.task=peg_in_hole --teleop.type=keyboard --dataset.num_episodes=5 --dataset.repo_id=me/peg_teleop
"""

import logging

from lerobot.configs import parser

from lerobot_juicer.datagen.dataset.config import GenerationReport
from lerobot_juicer.datagen.demos import DemosConfig, run
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, run_command

logger = logging.getLogger(__name__)


@parser.wrap()
def demos(cfg: DemosConfig) -> GenerationReport:
    if cfg.teleop.type:
        from lerobot_juicer.datagen.teleop import describe_keymap

        logger.info("teleoperation keys:\n%s", describe_keymap())
    report = run(cfg)
    logger.info(
        "%d episodes at %s: success %.0f%% over %d attempts, %.0f frames/s",
        report.episodes_written,
        report.root,
        100 * report.success_rate,
        report.attempts,
        report.frames_per_s,
    )
    return report


def main() -> None:
    run_command(demos, DATASET_RENAMES)


if __name__ == "__main__":
    main()
