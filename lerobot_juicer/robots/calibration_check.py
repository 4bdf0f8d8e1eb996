"""Does a real follower read its joints as the simulator does? Poses to hold, readings, per-joint verdict.

A policy trained in simulation sends joint targets in the simulator's convention: 0 at the zero pose
(upper arm vertical, forearm and gripper pointing straight ahead), positive shoulder_pan turning left
seen from above, positive shoulder_lift leaning forward, positive elbow_flex / wrist_flex pitching down,
positive wrist_roll turning the moving jaw up, gripper 0 closed to 100 open. A real arm calibrated by
`lerobot-calibrate` agrees only if it was held at the same middle pose and its servos turn the same way.

The check holds the arm in `POSES`, fits reading = slope * expected + offset per joint over them, and
flags an offset beyond a threshold or a negative slope (a sign flip): either turns every target of a
sim-trained policy into a different pose on the real arm.
"""

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.envs.robots import RobotSpec


@dataclass(frozen=True)
class Pose:
    """A pose to hold the arm in: body joint angles in degrees (motor order) and the gripper 0-100."""

    name: str
    how: str
    body_deg: tuple[float, ...]
    gripper: float


POSES: tuple[Pose, ...] = (
    Pose(
        "zero",
        "upper arm vertical; forearm and gripper level, pointing straight ahead, away from the base; "
        "jaws side by side with the moving jaw on the arm's left; gripper closed",
        (0.0, 0.0, 0.0, 0.0, 0.0),
        0.0,
    ),
    Pose(
        "left_down",
        "from zero: base turned 30 deg to the arm's left (counter-clockwise seen from above); upper arm "
        "leaning 15 deg back; forearm pitched 30 deg down at the elbow; gripper pitched 30 deg down at the "
        "wrist; wrist rolled a quarter turn so that the moving jaw points up; gripper fully open",
        (30.0, -15.0, 30.0, 30.0, 90.0),
        100.0,
    ),
    Pose(
        "right_up",
        "from zero: base turned 30 deg to the arm's right (clockwise seen from above); upper arm leaning "
        "15 deg forward; forearm pitched 30 deg up at the elbow; gripper pitched 30 deg up at the wrist; "
        "wrist rolled a quarter turn so that the moving jaw points down; gripper half open",
        (-30.0, 15.0, -30.0, -30.0, -90.0),
        50.0,
    ),
)


def expected_readings(arm: str | RobotSpec) -> dict[str, dict[str, float]]:
    """What the simulated `arm` reads in each pose: {pose: {"<motor>.pos": value in the follower's units}}."""
    spec = get_robot(arm) if isinstance(arm, str) else arm
    out = {}
    for pose in POSES:
        sim = np.append(np.deg2rad(pose.body_deg), 0.0)
        real = spec.to_real(sim)
        real[-1] = pose.gripper
        out[pose.name] = dict(zip(spec.feature_names, real.round(3).tolist(), strict=True))
    return out


@dataclass(frozen=True)
class JointVerdict:
    key: str
    offset: float  # what the real arm reads where the simulator reads 0, in the follower's units
    slope: float  # real change per simulated change; -1 is a sign flip
    residual: float  # largest misfit of a pose after offset and slope

    def problems(self, threshold: float) -> list[str]:
        found = []
        if self.slope < 0:
            found.append("sign flipped")
        if abs(self.offset) > threshold:
            found.append(f"offset {self.offset:+.1f} beyond {threshold:g}")
        return found


@dataclass(frozen=True)
class CalibrationReport:
    arm: str
    threshold: float
    joints: tuple[JointVerdict, ...]

    @property
    def ok(self) -> bool:
        return not any(j.problems(self.threshold) for j in self.joints)

    def table(self) -> str:
        """One line per joint: offset, slope, residual and what is wrong, then the overall verdict."""
        lines = [f"{'joint':<18}{'offset':>9}{'slope':>8}{'residual':>10}  verdict"]
        for j in self.joints:
            verdict = ", ".join(j.problems(self.threshold)) or "ok"
            lines.append(f"{j.key:<18}{j.offset:>+9.1f}{j.slope:>8.2f}{j.residual:>10.1f}  {verdict}")
        units = "degrees" if get_robot(self.arm).units == "degrees" else "-100..100 units"
        lines.append(
            f"{'OK' if self.ok else 'MISMATCH'}: offsets in {units} (gripper 0-100), threshold {self.threshold:g}"
        )
        return "\n".join(lines)


def compare(arm: str, readings: Mapping[str, Mapping[str, float]], threshold: float) -> CalibrationReport:
    """Fit each joint's readings over the poses against the simulator's values for them."""
    expected = expected_readings(arm)
    missing_poses = [p for p in expected if p not in readings]
    if missing_poses:
        raise ValueError(f"readings lack poses {missing_poses}; every one of {', '.join(expected)} is needed")
    verdicts = []
    for key in get_robot(arm).feature_names:
        absent = [p for p in expected if key not in readings[p]]
        if absent:
            raise ValueError(f"readings of poses {absent} lack {key!r}")
        x = np.array([expected[p][key] for p in expected])
        y = np.array([float(readings[p][key]) for p in expected])
        slope, offset = np.polyfit(x, y, 1)
        residual = float(np.abs(y - (slope * x + offset)).max())
        verdicts.append(JointVerdict(key, float(offset), float(slope), residual))
    return CalibrationReport(arm, threshold, tuple(verdicts))


def load_readings(path: Path) -> dict[str, dict[str, float]]:
    """A readings file: {"<pose>": {"<motor>.pos": value, ...}, ...} (what `save_readings` writes)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"cannot read readings file {path}: {e}") from e
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"readings file {path} must map each pose name to its joint readings")
    return {pose: {k: float(v) for k, v in joints.items()} for pose, joints in data.items()}


def save_readings(path: Path, readings: Mapping[str, Mapping[str, float]]) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(readings, indent=1))


# Free-camera views of the pictures (azimuth, elevation in degrees): level from the arm's right side, so
# that verticals stay vertical, and from behind its right shoulder, where the person posing it stands.
VIEWS = ((90.0, 0.0), (35.0, -25.0))


def render_poses(arm: str, directory: Path, size: tuple[int, int] = (320, 320)) -> list[Path]:
    """A picture of the simulated arm in each pose (two views side by side), for the person posing the
    real one."""
    import mujoco
    from PIL import Image

    from lerobot_juicer.envs.env import JuicerEnv

    spec = get_robot(arm)
    env = JuicerEnv(task="peg_in_hole", robot=arm, obs_type="state", terminate_on_success=False)
    renderer = mujoco.Renderer(env.model, *size)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (spec.workspace_center[0] * 0.6, 0.0, spec.reach * 0.55)
    camera.distance = spec.reach * 2.3
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for pose, target in expected_readings(spec).items():
        env.reset(seed=0)
        for _ in range(2 * env.options.fps):  # two seconds to get there under position control
            env.step(np.array(list(target.values())))
        views = []
        for camera.azimuth, camera.elevation in VIEWS:
            renderer.update_scene(env.data, camera)
            views.append(renderer.render())
        path = directory / f"{pose}.png"
        Image.fromarray(np.concatenate(views, axis=1)).save(path)
        paths.append(path)
    renderer.close()
    env.close()
    return paths
