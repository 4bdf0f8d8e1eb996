"""`--teleop.type=juicer_script`: replays a JSON script of actions, for headless LeRobot scripts and tests.

Laid out as LeRobot's own teleoperator packages; only the config is imported at plugin discovery.
"""

from lerobot_juicer.teleoperators.juicer_script.config_juicer_script import JuicerScriptConfig

__all__ = ["JuicerScript", "JuicerScriptConfig"]


def __getattr__(name: str):
    if name == "JuicerScript":
        from lerobot_juicer.teleoperators.juicer_script.juicer_script import JuicerScript

        return JuicerScript
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
