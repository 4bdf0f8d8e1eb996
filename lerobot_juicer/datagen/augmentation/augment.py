"""`juicer-augment`: JUICER's backward trajectory augmentation (Algorithm 1) around annotated bottlenecks.

For each output episode: reset the simulation to a bottleneck state of a demonstration, move the end
effector away along an interpolated path (linear in position, slerp in rotation) through IK, reverse
the executed actions into a correction, then — from the perturbed state — execute the correction and
the rest of the demonstration, to its end. The candidate is kept only if every part is where the
demonstration had it at a check point shortly after the bottleneck and at the end (within ε):
perturbations that knock a part or drop the grasp are discarded and counted by reason.

Replaying to the end makes the corrective frames reach the loss: LeRobot's training sampler starts no
sample in an episode's last `drop_n_last_frames` frames (horizon - n_action_steps - n_obs_steps + 1,
24 for juicer_dp's defaults), so the correction is followed by at least `min_replay` frames — the last
demonstrated action held, as the recorder's settle frames do, where the demonstration ends sooner.

    juicer-augment --input.root=outputs/demos --dataset.num_episodes=100 --dataset.repo_id=me/one_leg_aug
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_juicer.datagen.annotation.flags import BOTTLENECK, read_bottlenecks, require_sim_state
from lerobot_juicer.datagen.dataset.columns import read_columns
from lerobot_juicer.datagen.dataset.config import (
    DatasetConfig,
    DatasetRef,
    GenerationConfig,
    GenerationReport,
)
from lerobot_juicer.datagen.dataset.generate import generate
from lerobot_juicer.datagen.recording.episode import Episode, Frame, PlanningFailed, Source
from lerobot_juicer.transforms import rotation_about, slerp_rotation

logger = logging.getLogger(__name__)

DEFAULT_COLUMNS = {"timestamp", "frame_index", "episode_index", "index", "task_index"}
REFERENCE_REACH = 0.385  # SO-100: perturbation radii below are for this arm and scale with reach


@dataclass
class PerturbationConfig:
    # Distance of the perturbed end-effector position from the bottleneck (m, for an SO-100-sized arm;
    # scaled by the robot's reach).
    radius: tuple[float, float] = (0.015, 0.04)
    # Polar angle from straight up (deg): 0 = lift, 90 = sideways. Azimuth range (deg).
    polar_deg: tuple[float, float] = (0.0, 60.0)
    azimuth_deg: tuple[float, float] = (0.0, 360.0)
    # Maximum rotation of the end effector about a random axis (deg).
    rotation_deg: float = 10.0
    # Largest end-effector step per control step (m): sets how many interpolated steps the motion has.
    max_step: float = 0.003
    # Check point: this many steps after the demonstration's next gripper change past the bottleneck.
    check_steps: int = 10
    # Frames that follow the correction, at least (the demonstration from the bottleneck on, then its last
    # action held). At least the policy's horizon, so that every corrective frame starts training samples.
    min_replay: int = 32
    # Gripper command change (0–100 units) that counts as a gripper change.
    gripper_change: float = 10.0
    # Acceptance ε: every part within this distance (m) and angle (deg) of the demonstration's state.
    pos_tol: float = 0.01
    rot_tol_deg: float = 10.0
    # IK must put the tcp within this distance (m) of every interpolated pose, else it is unreachable.
    reach_tol: float = 0.004
    # Perturbations drawn per candidate until one's whole path is within reach (checked by kinematics
    # alone, before anything is simulated): a 5-DoF arm cannot take every 6-DoF pose near a bottleneck.
    reach_draws: int = 8


@dataclass
class AugmentConfig(GenerationConfig):
    # The annotated demonstrations to augment (`--input.repo_id`, `--input.root` for a local folder).
    input: DatasetRef = field(default_factory=DatasetRef)
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    dataset: DatasetConfig = field(default_factory=lambda: DatasetConfig(repo_id="local/juicer_augmented"))


@dataclass(frozen=True)
class Perturbation:
    offset: np.ndarray  # world-frame tcp translation (m)
    rotation: np.ndarray  # 3x3 world-frame rotation applied to the tcp orientation


def sample_perturbation(rng: np.random.Generator, cfg: PerturbationConfig, reach: float) -> Perturbation:
    scale = reach / REFERENCE_REACH
    r = rng.uniform(*cfg.radius) * scale
    theta = np.deg2rad(rng.uniform(*cfg.polar_deg))
    phi = np.deg2rad(rng.uniform(*cfg.azimuth_deg))
    offset = r * np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    axis = rng.normal(size=3)
    return Perturbation(
        offset, rotation_about(axis, np.deg2rad(rng.uniform(-cfg.rotation_deg, cfg.rotation_deg)))
    )


def check_point(gripper: np.ndarray, bottleneck: int, cfg: PerturbationConfig) -> int:
    """Frame index where the augmented episode is compared with the demonstration."""
    changed = np.flatnonzero(np.abs(gripper[bottleneck:] - gripper[bottleneck]) > cfg.gripper_change)
    end = len(gripper) - 1
    return end if changed.size == 0 else min(end, bottleneck + int(changed[0]) + cfg.check_steps)


def replay_frames(length: int, bottleneck: int, min_replay: int) -> list[int]:
    """Demonstration frames replayed after the correction: the bottleneck to the end, then the last frame
    repeated (its action held) until there are `min_replay`."""
    frames = list(range(bottleneck, length))
    return frames + [length - 1] * max(0, min_replay - len(frames))


def parts_match(env, demo_state: np.ndarray, cfg: PerturbationConfig) -> tuple[bool, str]:
    """Compare every movable part's pose now with the demonstration's at the check point; turns that the
    part's symmetry hides (a round bulb about its axis) do not count."""
    now = env.part_poses()
    saved = env.get_state()
    env.set_state(demo_state)
    demo = env.part_poses()
    env.set_state(saved)
    for name in env.task_impl.movable_parts:
        (p, q), (pd, qd) = now[name], demo[name]
        err = np.linalg.norm(p - pd)
        if err > cfg.pos_tol:
            logger.debug("%s off by %.1f mm at the check point", name, 1000 * err)
            return False, f"{name} not where the demonstration had it (position)"
        angle = env.task_impl.turned_deg(name, q, qd)
        if angle > cfg.rot_tol_deg:
            logger.debug("%s turned %.1f° at the check point", name, angle)
            return False, f"{name} not where the demonstration had it (rotation)"
    return True, ""


class InputEpisodes:
    """The source demonstrations as arrays (states, actions, tasks), loaded once per worker."""

    def __init__(self, root: Path, repo_id: str):
        from lerobot_juicer.datagen.annotation.flags import load_dataset

        dataset = load_dataset(repo_id, root)
        require_sim_state(dataset)
        self.bottlenecks = read_bottlenecks(dataset)
        table = read_columns(dataset, ["episode_index", "sim_state", "action", "task_index"])
        self._episodes = table["episode_index"]
        self._states = table["sim_state"]
        self._actions = table["action"].astype(np.float64)
        tasks = dataset.meta.tasks
        index_to_task = {int(i): t for t, i in zip(tasks.index, tasks["task_index"], strict=True)}
        self._tasks = [index_to_task[int(i)] for i in table["task_index"].reshape(-1)]

    def episode(self, ep: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        rows = np.flatnonzero(self._episodes == ep)
        return self._states[rows], self._actions[rows], [self._tasks[i] for i in rows]


def bottleneck_pairs(bottlenecks: dict[int, list[int]], seed: int) -> list[tuple[int, int]]:
    """Every (episode, bottleneck frame) once, in a seeded order: output episode i uses pair i mod n,
    which balances the output across bottlenecks."""
    pairs = [(ep, f) for ep, frames in sorted(bottlenecks.items()) for f in frames]
    order = np.random.default_rng(seed).permutation(len(pairs))
    return [pairs[i] for i in order]


@dataclass
class AugmentProducer:
    """Picklable episode source for the runner: one augmentation attempt per call."""

    root: Path
    repo_id: str
    cfg: PerturbationConfig
    pair_seed: int
    action_space: str = "joint"
    perturbation_override: Perturbation | None = None  # tests: a constructed perturbation
    _data: InputEpisodes | None = field(default=None, repr=False)
    _pairs: list | None = field(default=None, repr=False)

    def _load(self) -> None:
        if self._data is None:
            self._data = InputEpisodes(self.root, self.repo_id)
            if not self._data.bottlenecks:
                raise ValueError(
                    f"no bottlenecks annotated in {self.root}: run `juicer-annotate --auto=true "
                    f"--dataset.repo_id={self.repo_id} --dataset.root={self.root}` (or mark them in its web page)"
                )
            self._pairs = bottleneck_pairs(self._data.bottlenecks, self.pair_seed)

    def __call__(self, env, seed: int, index: int) -> Episode:
        self._load()
        ep, b = self._pairs[index % len(self._pairs)]
        states, actions, tasks = self._data.episode(ep)
        env.reset(seed=seed)
        env.set_state(states[b])
        held_target = env.robot.to_real(
            env.data.ctrl[env._act]
        )  # what the arm was tracking at the bottleneck
        perturbation, path, draws = self._reachable_perturbation(
            env, np.random.default_rng(seed), held_target
        )
        meta = {
            "source_episode": int(ep),
            "bottleneck_frame": int(b),
            "perturbation_m": float(np.linalg.norm(perturbation.offset)),
            "perturbation_draws": draws,
        }
        for target in path:
            env.step(target)
        obs = env._observation()
        # Back through the path's waypoints to the bottleneck's target, then the demonstration from b on;
        # the bottleneck flag marks where the correction hands over to the demonstration.
        correction = [*path[-2::-1], held_target]
        replay = replay_frames(len(actions), b, self.cfg.min_replay)
        plan = [(a, self._recorded(env, a), b, 0) for a in correction]
        plan += [
            (self._joint_target(env, actions[t]), actions[t], t, int(i == 0)) for i, t in enumerate(replay)
        ]
        # Before the plan step that replays the check point's frame, the parts must be where they were then.
        check = check_point(actions[:, -1], b, self.cfg)
        check_at = len(correction) + check - b
        frames: list[Frame] = []
        for i, (joint_target, recorded, src_frame, at_bottleneck) in enumerate(plan):
            if i == check_at:
                ok, reason = parts_match(env, states[check], self.cfg)
                if not ok:
                    return self._episode(frames, False, seed, meta, reason)
            frames.append(
                Frame(
                    obs,
                    recorded,
                    env.get_state(),
                    tasks[src_frame],
                    extras={"source_frame": src_frame, BOTTLENECK: at_bottleneck},
                )
            )
            obs, _, _, _, info = env.step(joint_target)
            if "failure_reason" in info:
                return self._episode(frames, False, seed, meta, "simulation unstable")
        ok, reason = parts_match(env, states[-1], self.cfg)
        return self._episode(frames, ok, seed, meta, reason and f"{reason} at the end")

    def _reachable_perturbation(
        self, env, rng: np.random.Generator, held_target: np.ndarray
    ) -> tuple[Perturbation, list[np.ndarray], int]:
        """The first of up to `reach_draws` sampled perturbations (one, when overridden) whose path is
        within reach, with that path and the number of draws it took."""
        draws = 1 if self.perturbation_override else self.cfg.reach_draws
        for draw in range(1, draws + 1):
            perturbation = self.perturbation_override or sample_perturbation(rng, self.cfg, env.robot.reach)
            path = self._path_away(env, perturbation, held_target)
            if path is not None:
                return perturbation, path, draw
        raise PlanningFailed(f"perturbed pose unreachable ({draws} draws)")

    def _path_away(self, env, perturbation: Perturbation, held_target: np.ndarray) -> list[np.ndarray] | None:
        """Joint targets that move the tcp from its pose now to the perturbed one in small interpolated
        steps, each solved from the one before (kinematics only: nothing is simulated); None when one of
        them leaves the tcp further than `reach_tol` from its pose."""
        site = env.data.site("robot/tcp")
        p0, r0 = site.xpos.copy(), site.xmat.reshape(3, 3).copy()
        p1, r1 = p0 + perturbation.offset, perturbation.rotation @ r0
        n = max(3, int(np.ceil(np.linalg.norm(perturbation.offset) / self.cfg.max_step)))
        start, path = env.joint_positions(), []
        for k in range(1, n + 1):
            t = k / n
            goal = p0 + t * (p1 - p0)
            # The gripper keeps doing what it did at the bottleneck.
            target = env.joint_target_for_pose(goal, slerp_rotation(r0, r1, t), held_target[-1], start=start)
            solved, _ = env.ik.forward(env.robot.to_sim(target))
            if np.linalg.norm(solved - goal) > self.cfg.reach_tol:
                return None
            path.append(target)
            start = target
        return path

    def _recorded(self, env, joint_target: np.ndarray) -> np.ndarray:
        """A joint target in the dataset's action space (ee datasets: the tcp pose it commands)."""
        return joint_target if self.action_space == "joint" else env.ee_action_for_joint_target(joint_target)

    def _joint_target(self, env, dataset_action: np.ndarray) -> np.ndarray:
        if self.action_space == "joint":
            return dataset_action
        from lerobot_juicer.transforms import rot6d_to_matrix

        return env.joint_target_for_pose(
            dataset_action[:3], rot6d_to_matrix(dataset_action[3:9]), dataset_action[-1]
        )

    @staticmethod
    def _episode(frames, ok, seed, meta: dict, reason) -> Episode:
        if not ok:
            meta = {**meta, "failure_reason": reason}
        return Episode(frames=frames, success=ok, source=Source.AUGMENTED, seed=seed, metadata=meta)


def output_features(root: Path, repo_id: str) -> dict[str, dict]:
    """The source's features (minus LeRobot's bookkeeping columns), so outputs merge with their source."""
    from lerobot_juicer.datagen.annotation.flags import BOTTLENECK_INFO, load_dataset

    features = {}
    for key, ft in load_dataset(repo_id, root).features.items():
        if key in DEFAULT_COLUMNS:
            continue
        ft = {k: v for k, v in ft.items() if k != "info"}
        if ft["dtype"] == "video":
            ft["info"] = {"is_depth_map": False}
        features[key] = {**ft, "shape": tuple(ft["shape"])}
    features.setdefault(BOTTLENECK, dict(BOTTLENECK_INFO))
    return features


def run(cfg: AugmentConfig, perturbation_override: Perturbation | None = None) -> GenerationReport:
    from lerobot_juicer.datagen.annotation.flags import load_dataset
    from lerobot_juicer.datagen.dataset.env_sidecar import read_env_config

    root, repo_id = cfg.input.resolve("input")
    dataset = load_dataset(repo_id, root)
    require_sim_state(dataset)
    if not read_bottlenecks(dataset):
        raise ValueError(
            f"no bottlenecks annotated in {root}: run `juicer-annotate --auto=true "
            f"--dataset.repo_id={repo_id} --dataset.root={root}` (or mark them in its web page)"
        )
    env_kwargs = {**read_env_config(root), "terminate_on_success": False, "action_space": "joint"}
    names = dataset.features["action"]["names"]
    from lerobot_juicer.envs.robot_catalog import get_robot

    robot = get_robot(env_kwargs["robot"])
    action_space = "joint" if list(names) == robot.feature_names else "ee"
    source = AugmentProducer(root, repo_id, cfg.perturbation, cfg.seed, action_space, perturbation_override)
    return generate(
        cfg,
        env_kwargs,
        output_features(root, repo_id),
        dataset.meta.fps,
        dataset.meta.robot_type or robot.name,
        source,
        generator="juicer-augment",
        card_details={
            "input": {"repo_id": repo_id, "root": str(root)},
            "perturbation": vars(cfg.perturbation),
        },
        state_size=dataset.features["sim_state"]["shape"][0],
    )
