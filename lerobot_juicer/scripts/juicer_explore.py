"""`juicer-explore`: LLM-guided data generation with verify & retry (ScalingUp's data collection).

juicer-explore --env.task=balance --env.robot=panda --dataset.num_episodes=50 --dataset.repo_id=me/balance
juicer-explore --env.task=drawer --llm.backend=openai --llm.api_base=http://127.0.0.1:8000/v1 \
    --llm.model_id=Qwen/Qwen2.5-7B-Instruct --dataset.num_episodes=20 --dataset.repo_id=me/drawer
juicer-explore ... --offline=true --overwrite=true   # the same generation again, from the reply cache
juicer-explore --env.task=mailbox --retry=false ...  # the no-retry baseline
"""

from lerobot_juicer.explore.command import ExploreCommandConfig, run
from lerobot_juicer.scripts.parsing import DATASET_RENAMES, generator_command, run_command

explore = generator_command(ExploreCommandConfig, run, "explored episodes kept")


def main() -> None:
    run_command(explore, DATASET_RENAMES)


if __name__ == "__main__":
    main()
