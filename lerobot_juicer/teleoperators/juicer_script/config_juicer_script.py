"""`JuicerScriptConfig`: the script file a `juicer_script` teleoperator replays."""

from dataclasses import dataclass
from pathlib import Path

from lerobot.teleoperators.config import TeleoperatorConfig


@TeleoperatorConfig.register_subclass("juicer_script")
@dataclass
class JuicerScriptConfig(TeleoperatorConfig):
    """A JSON list, one entry per `get_action` call: an object of joint targets (`{"shoulder_pan.pos":
    10.0, ...}`, as a leader arm reports) or a list of key names held (`["w", "space"]`, as LeRobot's
    keyboard reports). Past the end, joint targets repeat the last entry and key scripts hold no key."""

    path: Path | None = None
