"""Demonstrations for a task, by a scripted expert or by teleoperation (`juicer-demos`)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from lerobot_juicer.datagen.dataset.config import GenerationConfig, GenerationReport
from lerobot_juicer.datagen.dataset.generate import generate_for_env
from lerobot_juicer.datagen.recording.producers import ExpertProducer
from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

logger = logging.getLogger(__name__)


@dataclass
class TeleopConfig:
    # Empty: the task's scripted expert. Otherwise a teleoperation device (see lerobot_juicer.datagen.teleop).
    type: str | None = None
    # Serial port of a leader arm (so100_leader, so101_leader, koch_leader).
    port: str | None = None
    # What the operator watches: web (the front and wrist cameras on a local page), mujoco (MuJoCo's
    # viewer; needs a display), none, or auto (mujoco when DISPLAY/WAYLAND_DISPLAY is set, else web).
    view: str = "auto"
    # Port of the web view on 127.0.0.1 (0: any free one).
    view_port: int = 8766
    # Step in real time at --env.fps, so the frames' timestamps are the wall-clock time the operator saw.
    realtime: bool = True
    # Start each episode's recording at the operator's first input, not at the reset (no idle frames).
    start_on_input: bool = True

    def __post_init__(self):
        from lerobot_juicer.datagen.teleop.view import check_view

        check_view(self.view)


@dataclass
class DemosConfig(GenerationConfig):
    env: JuicerAssemblyEnvConfig = field(default_factory=JuicerAssemblyEnvConfig)
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    # Noise of the scripted expert (diversity across demonstrations); 0 = the nominal plan.
    expert_noise: float = 0.0
    # canonical: the same grasp every episode, as a person demonstrates (what a policy learns best from);
    # random: any feasible grasp (diverse data, harder to imitate from few episodes).
    expert_grasp: str = "canonical"

    def __post_init__(self):
        super().__post_init__()
        self.env.single_task()  # one task's dataset per run


@dataclass(frozen=True)
class ScriptedExpertFactory:
    task: str
    noise: float = 0.0
    grasp_choice: str = "canonical"

    def __call__(self, env):
        from lerobot_juicer.datagen.experts.pick_and_insert import make_expert

        return make_expert(self.task, noise=self.noise, grasp_choice=self.grasp_choice)


def run(cfg: DemosConfig) -> GenerationReport:
    if cfg.teleop.type:
        return _run_teleop(cfg)
    from lerobot_juicer.datagen.experts.pick_and_insert import make_expert

    make_expert(cfg.env.task, grasp_choice=cfg.expert_grasp)  # bad names fail now, with the choices
    factory = ScriptedExpertFactory(cfg.env.task, cfg.expert_noise, cfg.expert_grasp)
    return _generate(
        cfg,
        ExpertProducer(
            factory, max_steps=cfg.env.max_episode_steps, record_action_space=cfg.env.action_space
        ),
    )


def _run_teleop(cfg: DemosConfig) -> GenerationReport:
    """Teleop in this process (one env): the device and the view are closed however the run ends."""
    from lerobot_juicer.datagen.teleop import make_teleop_expert
    from lerobot_juicer.datagen.teleop.live import TeleopSession

    if cfg.num_workers != 1 or cfg.ray.address:
        raise ValueError("teleoperation drives one env here: use --num_workers=1 and no --ray.address")
    options = {"port": cfg.teleop.port} if cfg.teleop.port else {}
    expert = make_teleop_expert(cfg.teleop.type, start_on_input=cfg.teleop.start_on_input, **options)
    session = TeleopSession(
        expert,
        view=cfg.teleop.view,
        port=cfg.teleop.view_port,
        realtime=cfg.teleop.realtime,
        max_steps=cfg.env.max_episode_steps,
        record_action_space=cfg.env.action_space,
    )
    with session:
        return _generate(cfg, session)


def _generate(cfg: DemosConfig, producer) -> GenerationReport:
    return generate_for_env(
        cfg,
        cfg.env,
        producer,
        generator="juicer-demos",
        card_details={
            "teleop": cfg.teleop.type,
            "expert_noise": cfg.expert_noise,
            "expert_grasp": cfg.expert_grasp,
        },
    )
