"""`JuicerScript`: a teleoperator that replays a script, so LeRobot's scripts run without a person."""

import json
import logging
from pathlib import Path
from typing import Any

from lerobot.lerobot_types import RobotAction
from lerobot.teleoperators.teleoperator import Teleoperator

from lerobot_juicer.teleoperators.juicer_script.config_juicer_script import JuicerScriptConfig

logger = logging.getLogger(__name__)


def load_script(path: Path | None) -> list[dict[str, Any]]:
    """The script's actions: joint-target dicts as they are, key lists as `{key: None}` (LeRobot's keyboard)."""
    if path is None:
        raise ValueError("juicer_script needs --teleop.path=<a JSON list of actions>")
    try:
        entries = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"cannot read the teleop script {path}: {e}") from e
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"teleop script {path} must be a non-empty JSON list")
    kinds = {type(e) for e in entries}
    if not (kinds <= {dict} or kinds <= {list, str}):
        raise ValueError(
            f"teleop script {path} mixes entry kinds; use only objects (joint targets) "
            "or only lists of key names (held keys)"
        )
    if dict in kinds:
        return [{str(k): float(v) for k, v in e.items()} for e in entries]
    return [dict.fromkeys([e] if isinstance(e, str) else e) for e in entries]


class JuicerScript(Teleoperator):
    """Replays `JuicerScriptConfig.path`, one entry per `get_action` call."""

    config_class = JuicerScriptConfig
    name = "juicer_script"

    def __init__(self, config: JuicerScriptConfig):
        super().__init__(config)
        self.config = config
        self.steps = load_script(config.path)
        self.holds_joints = bool(self.steps[0]) and all(k.endswith(".pos") for k in self.steps[0])
        self._next = 0
        self._connected = False

    @property
    def action_features(self) -> dict:
        if self.holds_joints:
            return dict.fromkeys(self.steps[0], float)
        return {}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self, calibrate: bool = True) -> None:
        self._connected = True
        self._next = 0

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate."""

    def configure(self) -> None:
        """Nothing to configure."""

    def get_action(self) -> RobotAction:
        i, self._next = self._next, self._next + 1
        if i < len(self.steps):
            return dict(self.steps[i])
        return dict(self.steps[-1]) if self.holds_joints else {}

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """A script takes no feedback."""

    def disconnect(self) -> None:
        self._connected = False
