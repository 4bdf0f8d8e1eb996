"""`--robot.type=juicer_sim`: the MuJoCo world behind LeRobot's `Robot` API, with a real follower's features.

Laid out as LeRobot's own robot packages (`config_<name>.py`, `<name>.py`). Only the config is imported
eagerly, so registering the type at plugin discovery loads no simulator; `JuicerSim` loads on first use.
"""

from lerobot_juicer.robots.juicer_sim.config_juicer_sim import SIM_ARMS, JuicerSimConfig

__all__ = ["SIM_ARMS", "JuicerSim", "JuicerSimConfig"]


def __getattr__(name: str):
    if name == "JuicerSim":
        from lerobot_juicer.robots.juicer_sim.juicer_sim import JuicerSim

        return JuicerSim
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
