"""Demonstrations for a task, by a scripted expert or by teleoperation (`juicer-demos`)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from lerobot_juicer.datagen.dataset.config import GenerationConfig, GenerationReport
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.recording.episode import Source
from lerobot_juicer.datagen.recording.producers import ExpertProducer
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


@dataclass(frozen=True)
class ScriptedExpertFactory:
    task: str
    noise: float = 0.0
    grasp_choice: str = "canonical"

    def __call__(self, env):
        from lerobot_juicer.datagen.experts.pick_and_insert import make_expert

        return make_expert(self.task, noise=self.noise, grasp_choice=self.grasp_choice)


@dataclass(frozen=True)
class TeleopExpertFactory:
    kind: str
    port: str | None = None

    def __call__(self, env):
        from lerobot_juicer.datagen.teleop import make_teleop_expert

        options = {"port": self.port} if self.port else {}
        return make_teleop_expert(self.kind, **options)


def run(cfg: DemosConfig) -> GenerationReport:
    if cfg.teleop.type:
        if cfg.num_workers != 1:
            raise ValueError("teleoperation drives one env: use --num_workers=1")
        factory, source = TeleopExpertFactory(cfg.teleop.type, cfg.teleop.port), Source.TELEOP
    else:
        from lerobot_juicer.datagen.experts.pick_and_insert import make_expert

        make_expert(cfg.env.task, grasp_choice=cfg.expert_grasp)  # bad names fail now, with the choices
        factory = ScriptedExpertFactory(cfg.env.task, cfg.expert_noise, cfg.expert_grasp)
        source = Source.SCRIPTED
    from lerobot_juicer.envs.robot_catalog import get_robot

    robot = get_robot(cfg.env.robot)
    return generate(
        cfg,
        env_kwargs=cfg.env.generation_kwargs(),
        features=cfg.env.dataset_features(),
        fps=cfg.env.fps,
        robot_type=robot.lerobot_robot_type or robot.name,
        source=ExpertProducer(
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
