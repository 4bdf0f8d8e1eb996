"""`juicer-calibration-check`: does a real follower read its joints as the simulator does?

    juicer-calibration-check --robot.type=so100_follower --robot.port=/dev/ttyACM0 --robot.id=my_arm \
        --save_readings=outputs/calibration/my_arm.json --pictures=outputs/calibration/poses
    juicer-calibration-check --readings=outputs/calibration/my_arm.json --arm=so100

Shows the poses to hold the arm in (words, the values the simulator reads there and, with
`--pictures`, images of the simulated arm), reads the follower's joints in each through LeRobot's robot
API (torque off, so the arm moves by hand) or takes them from a readings file, and prints each joint's
offset, slope and sign. Exits 1 when an offset exceeds `--threshold` or a joint turns the other way:
a policy trained in simulation would then reach other poses than it was trained on.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser
from lerobot.robots import RobotConfig, koch_follower, so_follower  # noqa: F401  (registers their types)

from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.errors import UserError
from lerobot_juicer.robots.calibration_check import (
    POSES,
    compare,
    expected_readings,
    load_readings,
    render_poses,
    save_readings,
)
from lerobot_juicer.robots.juicer_sim.config_juicer_sim import SIM_ARMS
from lerobot_juicer.scripts.parsing import run_command

logger = logging.getLogger(__name__)
# LeRobot follower type -> the simulated arm with its convention.
ARM_OF_FOLLOWER = {ROBOTS[a].lerobot_robot_type: a for a in SIM_ARMS}


@dataclass
class CalibrationCheckConfig:
    # The real follower to read, as on lerobot-record (--robot.type=so100_follower --robot.port=... --robot.id=...).
    robot: RobotConfig | None = None
    # Or a readings file of an earlier check: {"<pose>": {"<motor>.pos": value, ...}, ...}.
    readings: Path | None = None
    # Simulated arm to compare with (so100, so101, koch); taken from --robot.type when not given.
    arm: str | None = None
    # Largest offset allowed, in the follower's units (degrees for SO arms, -100..100 for Koch body joints).
    threshold: float = 10.0
    # Where to write the readings taken from the robot (JSON), for a later --readings run.
    save_readings: Path | None = None
    # Folder for a picture of the simulated arm in each pose.
    pictures: Path | None = None

    def __post_init__(self):
        if (self.robot is None) == (self.readings is None):
            raise ValueError(
                "give exactly one of --robot.type=<follower> (read the arm) or --readings=<file>"
            )
        if self.arm is None and self.robot is not None:
            # juicer_sim names its arm in `robot`; a LeRobot follower by its type.
            self.arm = getattr(self.robot, "robot", None) or ARM_OF_FOLLOWER.get(self.robot.type)
        if self.arm not in SIM_ARMS:
            raise ValueError(
                f"unknown arm {self.arm!r}; choose one of: {', '.join(SIM_ARMS)} (--arm), "
                f"or a follower: {', '.join(ARM_OF_FOLLOWER)}"
            )
        if self.threshold <= 0:
            raise ValueError(f"threshold must be positive, got {self.threshold}")


def _show_poses(arm: str, pictures: Path | None) -> None:
    expected = expected_readings(arm)
    if pictures is not None:
        paths = render_poses(arm, pictures)
        logger.info("Pictures of the simulated %s in each pose: %s", arm, ", ".join(map(str, paths)))
    for i, pose in enumerate(POSES, 1):
        values = ", ".join(f"{k} {v:+.1f}" for k, v in expected[pose.name].items())
        logger.info(
            "Pose %d/%d '%s': %s.\n  The simulator reads: %s", i, len(POSES), pose.name, pose.how, values
        )


def read_follower(robot_cfg: RobotConfig, arm: str) -> dict[str, dict[str, float]]:
    """Joint readings of the follower in each pose, the arm moved by hand between Enter presses."""
    from lerobot.robots import make_robot_from_config

    keys = ROBOTS[arm].feature_names
    robot = make_robot_from_config(robot_cfg)
    robot.connect(calibrate=False)  # the calibration under test is the one already on the arm
    try:
        if not robot.is_calibrated:
            raise UserError(f"{robot} has no calibration; run lerobot-calibrate for it first")
        bus = getattr(robot, "bus", None)
        if bus is not None:
            bus.disable_torque()  # so that a person can move it
        readings = {}
        for i, pose in enumerate(POSES, 1):
            input(f"Put the arm in pose {i}/{len(POSES)} '{pose.name}' and press Enter: ")
            obs = robot.get_observation()
            missing = [k for k in keys if k not in obs]
            if missing:
                raise UserError(f"{robot} reports no {missing}: it is not a {arm} follower")
            readings[pose.name] = {k: float(obs[k]) for k in keys}
    finally:
        robot.disconnect()
    return readings


@parser.wrap()
def check_command(cfg: CalibrationCheckConfig) -> None:
    _show_poses(cfg.arm, cfg.pictures)
    if cfg.readings is not None:
        readings = load_readings(cfg.readings)
    else:
        readings = read_follower(cfg.robot, cfg.arm)
        if cfg.save_readings is not None:
            save_readings(cfg.save_readings, readings)
            logger.info("Readings written to %s", cfg.save_readings)
    report = compare(cfg.arm, readings, cfg.threshold)
    logger.info("%s", report.table())
    if not report.ok:
        logger.info(
            "Offsets: re-run lerobot-calibrate with the arm held in pose 'zero' when it asks for the middle of "
            "its range. A flipped sign: invert that motor's drive_mode in its calibration file (or turn the "
            "servo horn around) and check again."
        )
        raise SystemExit(1)


def main() -> None:
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # --robot.type=juicer_sim and other plugins' followers
    run_command(check_command)


if __name__ == "__main__":
    main()
