"""`juicer-annotate`: mark bottleneck frames of a simulation-recorded dataset, automatically or by hand.

    juicer-annotate --auto=true --dataset.repo_id=me/peg_demos --dataset.root=data/peg_demos   # propose, save
    juicer-annotate --dataset.repo_id=me/peg_demos --dataset.root=data/peg_demos               # review page
    juicer-annotate --auto=true --states=record.npz --dataset.repo_id=me/sim_rec --dataset.root=data/sim_rec
        # a `lerobot-record --robot.type=juicer_sim --robot.state_log=record.npz` dataset: states first

The marks are the dataset's `bottleneck` column, so they travel with the dataset and can be edited again
later. The page (http://127.0.0.1:8765/) shows the front and wrist cameras (or the scene rendered from the
recorded simulation state), the saved marks and the automatic proposals; its keys are listed on it.
"""

from lerobot.configs import parser

from lerobot_juicer.datagen.annotation.annotate import AnnotateConfig, annotate
from lerobot_juicer.scripts.parsing import run_command

RENAMES = {"repo_id": "dataset.repo_id", "root": "dataset.root"}


@parser.wrap()
def annotate_command(cfg: AnnotateConfig) -> None:
    annotate(cfg)


def main() -> None:
    run_command(annotate_command, RENAMES)


if __name__ == "__main__":
    main()
