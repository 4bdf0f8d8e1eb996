"""lerobot-juicer: data-efficient imitation (JUICER) and language-guided data generation for LeRobot."""

__version__ = "0.1.0"


def register_all() -> None:
    """Register every policy, env, robot and teleoperator type we ship with LeRobot's registries
    (idempotent)."""
    from lerobot_juicer.envs import configs as _env_configs  # noqa: F401
    from lerobot_juicer.policies.juicer_dp import configuration_juicer_dp as _policy_config  # noqa: F401
    from lerobot_juicer.robots.juicer_sim import config_juicer_sim as _robot_config  # noqa: F401
    from lerobot_juicer.teleoperators.juicer_script import config_juicer_script as _teleop_config  # noqa: F401
