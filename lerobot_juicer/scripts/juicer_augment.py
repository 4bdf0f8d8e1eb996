"""`juicer-augment`: JUICER's backward trajectory augmentation of annotated demonstrations.

    juicer-augment --input.repo_id=me/peg_demos --input.root=data/peg_demos \
        --dataset.num_episodes=100 --dataset.repo_id=me/peg_aug
"""

from lerobot_juicer.datagen.augmentation.augment import AugmentConfig, run
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, generator_command, run_command

RENAMES = {**DATASET_RENAMES, "source": "input.repo_id (a Hub id) or --input.root (a local folder)"}

augment = generator_command(AugmentConfig, run, "augmented episodes")


def main() -> None:
    run_command(augment, RENAMES)


if __name__ == "__main__":
    main()
