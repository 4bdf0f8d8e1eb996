"""`juicer-demos`: demonstrations for a task, by a scripted expert or by teleoperation, as a dataset.

juicer-demos --env.task=one_leg --env.robot=so100 --num_episodes=10 --repo_id=me/one_leg_demos
juicer-demos --env.task=peg_in_hole --teleop.type=keyboard --num_episodes=5 --repo_id=me/peg_teleop
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from lerobot_juicer.cli import parse_flags
from lerobot_juicer.datagen.episode import Source
from lerobot_juicer.datagen.runner import GenerationConfig, GenerationReport, generate
from lerobot_juicer.datagen.sources import ExpertSource
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

logger = logging.getLogger(__name__)


@dataclass
class TeleopConfig:
    # Empty: the task's scripted expert. Otherwise a teleoperation device (see lerobot_juicer.datagen.teleop).
    type: str | None = None
    # Serial port of a leader arm (so100_leader, so101_leader, koch_leader).
    port: str | None = None


@dataclass
class DemosConfig(GenerationConfig):
    env: JuicerAssemblyEnvConfig = field(default_factory=JuicerAssemblyEnvConfig)
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    # Noise of the scripted expert (diversity across demonstrations); 0 = the nominal plan.
    expert_noise: float = 0.0
    # canonical: the same grasp every episode, as a person demonstrates (what a policy learns best from);
    # random: any feasible grasp (diverse data, harder to imitate from few episodes).
    expert_grasp: str = "canonical"
    repo_id: str = "local/juicer_demos"


@dataclass(frozen=True)
class ScriptedExpertFactory:
    task: str
    noise: float = 0.0
    grasp_choice: str = "canonical"

    def __call__(self, env):
        from lerobot_juicer.datagen.experts import make_expert

        return make_expert(self.task, noise=self.noise, grasp_choice=self.grasp_choice)


@dataclass(frozen=True)
class TeleopExpertFactory:
    kind: str
    port: str | None = None

    def __call__(self, env):
        from lerobot_juicer.datagen.teleop import make_teleop_expert

        options = {"port": self.port} if self.port else {}
        return make_teleop_expert(self.kind, **options)


def env_kwargs_for_generation(env_cfg: JuicerAssemblyEnvConfig) -> dict:
    """The worker env: the user's env config, driven in joint space (experts command joint targets)."""
    kwargs = {k: v for k, v in env_cfg.gym_kwargs.items() if k != "max_episode_steps"}
    return {**kwargs, "task": env_cfg.task, "action_space": "joint", "terminate_on_success": True}


def run(cfg: DemosConfig) -> GenerationReport:
    if cfg.teleop.type:
        if cfg.num_workers != 1:
            raise ValueError("teleoperation drives one env: use --num_workers=1")
        factory, source = TeleopExpertFactory(cfg.teleop.type, cfg.teleop.port), Source.TELEOP
    else:
        from lerobot_juicer.datagen.experts import make_expert

        make_expert(cfg.env.task, grasp_choice=cfg.expert_grasp)  # bad names fail now, with the choices
        factory = ScriptedExpertFactory(cfg.env.task, cfg.expert_noise, cfg.expert_grasp)
        source = Source.SCRIPTED
    from lerobot_juicer.envs.robot_catalog import get_robot

    robot = get_robot(cfg.env.robot)
    return generate(
        cfg,
        env_kwargs=env_kwargs_for_generation(cfg.env),
        features=cfg.env.dataset_features(),
        fps=cfg.env.fps,
        robot_type=robot.lerobot_robot_type or robot.name,
        source=ExpertSource(
            factory,
            source=source,
            max_steps=cfg.env.max_episode_steps,
            record_action_space=cfg.env.action_space,
        ),
        generator="juicer-demos",
        card_details={
            "teleop": cfg.teleop.type,
            "expert_noise": cfg.expert_noise,
            "expert_grasp": cfg.expert_grasp,
        },
    )


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    cfg = parse_flags(DemosConfig)
    if cfg.teleop.type:
        from lerobot_juicer.datagen.teleop import describe_keymap

        logger.info("teleoperation keys:\n%s", describe_keymap())
    try:
        report = run(cfg)
    except Exception as e:
        from lerobot_juicer.datagen.teleop import TeleopClosedError, TeleopUnavailableError

        if isinstance(e, TeleopUnavailableError | TeleopClosedError):
            raise SystemExit(f"juicer-demos: {e}") from e
        raise
    logger.info(
        "%d episodes at %s: success %.0f%% over %d attempts, %.0f frames/s",
        report.episodes_written,
        report.root,
        100 * report.success_rate,
        report.attempts,
        report.frames_per_s,
    )


if __name__ == "__main__":
    main()
