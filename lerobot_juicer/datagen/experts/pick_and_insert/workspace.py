"""What every phase of a pick-and-insert episode plans with: the expert's settings (`ExpertConfig`), the
planning tools built on the env's own model (`Workspace`), and the plan the phases fill in."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.screw import ScrewConfig
from lerobot_juicer.datagen.experts.primitives.collision import CollisionChecker, CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.geometry import RayCaster, handle_mesh, part_mesh
from lerobot_juicer.datagen.experts.primitives.grasp import (
    GRIPPER_CLOSED,
    GRIPPER_OPEN,
    GraspConfig,
    gripper_opening,
)
from lerobot_juicer.datagen.experts.primitives.motions import CartesianConfig, with_gripper
from lerobot_juicer.datagen.experts.primitives.placement import Placement, PlacementConfig
from lerobot_juicer.datagen.experts.primitives.planner import (
    JointPlanner,
    PlannerConfig,
    TimingConfig,
    first_invalid,
    time_parametrize,
)
from lerobot_juicer.envs.ik import EndEffectorIK, IKConfig
from lerobot_juicer.transforms import invert, make_pose, pose_distance, pose_from_quat

if TYPE_CHECKING:
    import trimesh

    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.tasks.assembly import Assembly


@dataclass(frozen=True)
class ExpertConfig:
    """Everything a pick-and-insert expert needs; tasks override the parts that differ."""

    grasp: GraspConfig = GraspConfig()
    placement: PlacementConfig = PlacementConfig()
    planner: PlannerConfig = PlannerConfig()
    timing: TimingConfig = TimingConfig()
    approach: CartesianConfig = CartesianConfig(linear_speed=0.06)
    insertion: CartesianConfig = CartesianConfig(linear_speed=0.03)
    ik: IKConfig = IKConfig(iterations=80, orientation_cost=0.5)
    assembly: int = 0  # which of the task's assemblies to perform
    noise: float = 0.0  # rad: amplitude of smooth detours added to free-space moves (diversity)
    # canonical: the grasp a demonstrator would take (straight down, least wrist turn), the same every
    # episode, for demonstrations a policy learns from; random: any feasible grasp, for diverse exploration.
    grasp_choice: str = "canonical"
    max_grasps: int = 6  # feasible grasps tried before giving up on an initial state
    lift_height: float = 0.05  # m, straight up after closing
    retreat_distance: float = 0.05  # m back along the approach after releasing
    gripper_steps: int = 15
    settle_steps: int = 8
    replan_tolerance: tuple[float, float] = (0.002, np.deg2rad(3.0))  # grasp drift that triggers a re-plan
    # m above the place pose where the insertion stops to measure the grasp and re-aim, nearest last: for
    # a part that keeps turning in the jaws while it is lowered (a leg held across its diameter).
    reaim_heights: tuple[float, ...] = ()
    screw: ScrewConfig = ScrewConfig()  # turning a part home once its thread has caught it


@dataclass
class PlaceStage:
    """Transport to above the parent, then the insertion: apart, so the insertion can be re-aimed."""

    transit: np.ndarray
    insertion: list[np.ndarray]
    placement: Placement
    held: HeldPart


@dataclass
class Plan:
    """Joint targets (sim units, all motors) of an episode: the pick, then the place stage."""

    pick: list[np.ndarray]
    held: HeldPart
    place: PlaceStage | None = None


def stack(segments: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(segments, axis=0)


def backoff_direction(tcp_place: np.ndarray, tcp_pre: np.ndarray) -> np.ndarray:
    """Unit vector from a place pose to its pre-place pose: the way the part comes out of its parent."""
    offset = tcp_pre[:3, 3] - tcp_place[:3, 3]
    return offset / (np.linalg.norm(offset) or 1.0)


@dataclass
class Tools:
    """The planning tools of one env model: IK on the arm it simulates, collision checks, the part's mesh
    (and its handle's, where the grasp names one)."""

    ik: EndEffectorIK
    checker: CollisionChecker
    caster: RayCaster
    handle: trimesh.Trimesh | None = None

    @classmethod
    def for_env(cls, env: JuicerEnv, config: ExpertConfig) -> Tools:
        assembly = env.task_impl.assemblies[config.assembly]
        return cls(
            ik=env.make_ik(config.ik),
            checker=CollisionChecker(env.model, env.robot),
            caster=RayCaster(part_mesh(env.model, assembly.child)),
            handle=None
            if config.grasp.handle is None
            else handle_mesh(env.model, assembly.child, config.grasp.handle),
        )


class Workspace:
    """One episode's planning context: the env in its current state, the tools, the seeded random stream."""

    def __init__(self, env: JuicerEnv, config: ExpertConfig, tools: Tools, rng: np.random.Generator):
        self.env, self.config, self.rng = env, config, rng  # grasp sampling
        # Planner seeds and noise each draw from a child stream of their own: noise on or off leaves the
        # grasps and the plans of a seed as they were.
        self.plan_rng, self.noise_rng = rng.spawn(2)
        self.ik, self.checker, self.caster, self.handle = tools.ik, tools.checker, tools.caster, tools.handle
        self.assembly: Assembly = env.task_impl.assemblies[config.assembly]
        self.checker.sync(env.data)
        self.bounds = env.robot.sim_ranges[:-1].copy()
        self.real_ranges = env.robot.real_ranges
        self.g_open = gripper_opening(env.robot, GRIPPER_OPEN[env.robot.gripper.kind])
        self.g_closed = gripper_opening(env.robot, GRIPPER_CLOSED)

    @property
    def vertices(self) -> np.ndarray:
        """The held part's mesh vertices in its own frame."""
        return np.asarray(self.caster.mesh.vertices)

    # ------------------------------------------------------------ measured state
    def part_pose(self, part: str) -> np.ndarray:
        pos, quat = self.env.part_poses()[part]
        return pose_from_quat(pos, quat)

    def q_now(self) -> np.ndarray:
        return self.env.data.qpos[self.env._qadr].copy()

    def measured_grasp(self, part: str) -> np.ndarray:
        """Where the part really sits in the hand (tcp_from_part), from the simulation."""
        tcp = self.env.data.site("robot/tcp")
        return invert(make_pose(tcp.xpos, tcp.xmat.reshape(3, 3))) @ self.part_pose(part)

    def drifted(self, measured: np.ndarray, planned: np.ndarray) -> bool:
        dp, dr = pose_distance(measured, planned)
        return dp > self.config.replan_tolerance[0] or dr > self.config.replan_tolerance[1]

    # ------------------------------------------------------------ shared planning helpers
    def held_gripper_q(self) -> float:
        """Nominal gripper joint value with the part between the jaws, for collision checks in transit."""
        return max(self.g_closed, min(self.g_open, self.g_closed + 0.5 * (self.g_open - self.g_closed)))

    def carry_valid(self, held: HeldPart, gripper: float) -> Callable[[np.ndarray], bool]:
        query = CollisionQuery(held)
        return lambda q: self.checker.is_valid(np.append(q, gripper), query)

    def free_move(self, q_from: np.ndarray, q_to: np.ndarray, gripper: float, query: CollisionQuery):
        """Planned, time-parametrised, optionally perturbed free-space move (arm joints only)."""

        def valid(q):
            return self.checker.is_valid(np.append(q, gripper), query)

        planner = JointPlanner(
            self.bounds, valid, replace(self.config.planner, seed=int(self.plan_rng.integers(2**31)))
        )
        path = planner.plan(q_from, q_to).path
        timed = time_parametrize(path, self.config.timing)
        if self.config.noise > 0 and len(timed) > 2:
            bump = np.sin(np.linspace(0.0, np.pi, len(timed)))[:, None]
            noisy = timed + bump * self.noise_rng.normal(0.0, self.config.noise, timed.shape[1])
            noisy = np.clip(noisy, self.bounds[:, 0], self.bounds[:, 1])
            if first_invalid(noisy, valid, self.config.planner.check_step) is None:
                timed = noisy
        return with_gripper(timed, gripper)
