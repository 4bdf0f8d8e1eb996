"""`juicer-demos`: demonstrations for a task, by a scripted expert or by teleoperation, as a dataset.

juicer-demos --env.task=one_leg --env.robot=so100 --dataset.num_episodes=10 --dataset.repo_id=me/one_leg_demos
juicer-demos --env.task=peg_in_hole --teleop.type=keyboard --dataset.num_episodes=5 --dataset.repo_id=me/peg_teleop
juicer-demos --env.task=peg_in_hole --teleop.type=browser --dataset.repo_id=me/peg_teleop   # keys typed on the page

Teleop runs in real time at --env.fps and shows the cameras at http://127.0.0.1:8766/ (--teleop.view=web, the
default without a display) or in MuJoCo's viewer (--teleop.view=mujoco, the default with one).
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
    try:
        report = run(cfg)
    except KeyboardInterrupt:  # the device and the live view are closed by then
        raise SystemExit(
            "juicer-demos: interrupted; the episodes already written are kept: rerun with --resume=true"
        ) from None
    logger.info(report.summary("episodes"))
    return report


def main() -> None:
    run_command(demos, DATASET_RENAMES)


if __name__ == "__main__":
    main()
