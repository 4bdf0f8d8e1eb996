"""`JuicerSimConfig`: what `--robot.type=juicer_sim` accepts on every LeRobot script.

The fields name the simulated world (task, arm, cameras, randomness, seed); everything a LeRobot script
reads from the robot (motor keys, units, camera names and shapes) then equals what the same arm's real
follower (`so100_follower`, `so101_follower`, `koch_follower`) reports with cameras of that size.
"""

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.robots.config import RobotConfig

from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.envs.scene import CAMERAS
from lerobot_juicer.envs.tasks import Randomness, get_task_class

# The simulated arms that stand in for a LeRobot follower (the Panda has none).
SIM_ARMS = ("so100", "so101", "koch")


def _choose(value: str, choices, what: str) -> None:
    if value not in choices:
        raise ValueError(f"unknown {what} {value!r}; choose one of: {', '.join(choices)}")


@RobotConfig.register_subclass("juicer_sim")
@dataclass
class JuicerSimConfig(RobotConfig):
    """The simulated follower. Time advances by one control period (1/`fps` s) per `send_action`."""

    # Task of the world: peg_in_hole, one_leg, or a tabletop task (its instruction is logged at connect).
    task: str = "peg_in_hole"
    # Simulated arm: so100, so101 (degrees, gripper 0-100) or koch (-100..100 per joint, gripper 0-100).
    robot: str = "so100"
    # Simulated cameras to report, by name (front, wrist); each becomes an (h, w, 3) uint8 observation.
    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    camera_height: int = 224
    camera_width: int = 224
    # Control rate of the simulation: set it to the script's --fps / --dataset.fps.
    fps: int = 30
    # Initial scatter of the parts: low, med or high.
    randomness: str = "low"
    # Seed of the first scene; every redraw of the scene uses the next one.
    seed: int = 0
    # Simulated seconds after which the scene is drawn anew (next seed); None keeps one scene per
    # connection, as a real table that a person resets.
    episode_s: float | None = None
    # As so100_follower's: the largest change of a joint target per action (real units), or None.
    max_relative_target: float | dict[str, float] | None = None
    # File (.npz) written at disconnect with the flat simulation state of every observation, its time
    # and joint positions, so that recorded episodes can be re-rendered; None writes nothing.
    state_log: Path | None = None

    def __post_init__(self):
        # LeRobot's base check reads camera *configs*; these cameras are names of simulated ones.
        _choose(self.robot, SIM_ARMS, "robot")
        get_task_class(self.task)  # unknown tasks fail listing the valid ones
        _choose(self.randomness, [r.value for r in Randomness], "randomness")
        for cam in self.cameras:
            _choose(cam, CAMERAS, "camera")
        if len(set(self.cameras)) != len(self.cameras):
            raise ValueError(f"cameras {self.cameras} name a camera twice")
        if self.camera_height <= 0 or self.camera_width <= 0:
            raise ValueError(
                f"camera_height and camera_width must be positive, got {self.camera_height}x{self.camera_width}"
            )
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        if self.episode_s is not None and self.episode_s <= 0:
            raise ValueError(f"episode_s must be positive or None, got {self.episode_s}")

    @property
    def motor_names(self) -> tuple[str, ...]:
        """The follower's motors, in LeRobot's order."""
        return get_robot(self.robot).motor_names
