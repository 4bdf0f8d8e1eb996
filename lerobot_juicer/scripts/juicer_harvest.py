"""`juicer-harvest`: collect-and-infer, rolling a policy out in the env and keeping its successes.

    juicer-harvest --policy.path=outputs/train/.../pretrained_model --env.task=peg_in_hole \
        --dataset.num_episodes=50 --dataset.repo_id=me/peg_rollouts
"""

from lerobot_juicer.datagen.harvest.harvest import HarvestConfig, run
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, generator_command, run_command

harvest = generator_command(HarvestConfig, run, "rollouts kept")


def main() -> None:
    run_command(harvest, DATASET_RENAMES)


if __name__ == "__main__":
    main()
