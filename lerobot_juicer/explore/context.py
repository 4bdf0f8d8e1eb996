"""What every exploration skill works with: the settings (`ExploreConfig`), the planning tools of an env
model (`Tools`), the episode's random streams (`ExploreRngs`) and `SkillContext`, which resolves
state-API names to bodies, meshes and poses and turns plans into played control steps.

Lengths in the settings are metres at layout scale 1 (the Panda's ScalingUp layout) and are multiplied
by the task's `scale`, so a 5-DoF arm's smaller world gets proportionally smaller moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from lerobot_juicer.datagen.experts.primitives.collision import CollisionChecker, CollisionQuery
from lerobot_juicer.datagen.experts.primitives.geometry import body_mesh
from lerobot_juicer.datagen.experts.primitives.grasp import (
    GRIPPER_CLOSED,
    GraspConfig,
    gripper_opening,
    open_gap,
)
from lerobot_juicer.datagen.experts.primitives.motions import (
    CartesianConfig,
    cartesian_segment,
    gripper_segment,
    with_gripper,
)
from lerobot_juicer.datagen.experts.primitives.planner import (
    JointPlanner,
    PlannerConfig,
    TimingConfig,
    time_parametrize,
)
from lerobot_juicer.datagen.experts.primitives.surface_placement import SurfacePlacementConfig
from lerobot_juicer.envs.ik import EndEffectorIK, IKConfig
from lerobot_juicer.envs.naming import PART_PREFIX
from lerobot_juicer.envs.robots import GripperKind
from lerobot_juicer.seeding import EXPLORE_GRASP, EXPLORE_MOTION, EXPLORE_PLACE, purpose_rng
from lerobot_juicer.transforms import make_pose

if TYPE_CHECKING:
    import trimesh

    from lerobot_juicer.envs.env import JuicerEnv
    from lerobot_juicer.envs.state_api import EnvState
    from lerobot_juicer.explore.control import Controller


@dataclass(frozen=True)
class ExploreConfig:
    """Settings of the exploration skills (ScalingUp's constants where it has them)."""

    # 500 surface samples per attempt, each with 4 approach yaws (and its own tilt and depth).
    # A pre-grasp the arm cannot back off to is tried at 60 % and 35 % of its distance. The open fingers'
    # overlap with the object is unbounded: with the assembly experts' 1 mm bound, catapult's block on
    # SO-100 seed 0 finds no grasp that loads it onto the arm (not diagnosed).
    grasp: GraspConfig = GraspConfig(
        n_points=500,
        yaws_per_point=4,
        max_tilt=np.deg2rad(30.0),
        pregrasp_shares=(1.0, 0.6, 0.35),
        touch_depth=float("inf"),
    )
    # Handles, lids and flags are often grasped from the side: approaches up to this far from straight down.
    articulated_max_from_down: float = np.deg2rad(100.0)
    # Where no grasp of a part's handle is found, a second try (`grasp_config(pinch=True)`): a handle lying
    # close to its part is sampled more densely, leaned further (a 5-DoF arm reaches a handle near its base
    # only leaning outward) and pinched nearer the fingertips, which stay off the part behind it.
    articulated_points: int = 1000
    articulated_max_tilt: float = np.deg2rad(45.0)
    articulated_setback: tuple[float, float] = (0.15, 0.45)  # × finger length, as `GraspConfig.tcp_setback`
    pregrasp: tuple[float, float] = (0.1, 0.2)  # m back along the approach; picks lift back by as much
    jaw_margin: float = 0.004  # m of the open gap left free around the widest graspable object
    # Grasps of a hinged part close at least this far from the hinge's axis (see `skills.grasp_link`).
    hinge_closing_angle: float = np.deg2rad(50.0)
    # A hinge is turned with the hand turning along unless that covers less of the arc than this.
    turn_share: float = 0.8
    feasible_grasps: int = 4  # reachable grasps tried for a free-space path per attempt
    # Grasps tried in the scripted experts' order (`canonical_order`: straight down, turned least from
    # the hand, at the part's middle) instead of the sampler's random one.
    canonical_grasps: bool = False
    # m off the part's middle that cost as much as 1 rad of turn there: objects here are larger than the
    # assembly parts, whose order takes 2 mm, so a turned grasp is dearer than one off the middle.
    canonical_centre_scale: float = 0.05
    placement: SurfacePlacementConfig = SurfacePlacementConfig()
    feasible_placements: int = 3
    planner: PlannerConfig = PlannerConfig(max_iterations=3000, attempts=2)
    ik: IKConfig = IKConfig(iterations=80, orientation_cost=0.5)
    max_joint_velocity: float = 1.0  # rad/s of free-space moves
    linear_speed: float = 0.1  # m/s of straight moves (approach, lift, pulls)
    gripper_seconds: float = 0.5  # to open or close
    settle_seconds: float = 0.3  # held after closing on something and after pressing
    backoff: float = 0.1  # m the hand backs away after a release and when recovering
    press_clearance: float = 0.03  # m above a button's top where a press starts
    press_overshoot: float = 0.5  # share of the remaining travel pressed beyond the joint's top
    # Real-unit gripper commands the hand opens to: a Panda opens fully for the widest objects.
    open_command: dict[GripperKind, float] = field(
        default_factory=lambda: {GripperKind.JAW: 60.0, GripperKind.PARALLEL: 100.0}
    )


@dataclass(frozen=True)
class ExploreRngs:
    """One stream per purpose, so drawing more grasps never shifts the placements (`seeding`)."""

    grasp: np.random.Generator
    place: np.random.Generator
    motion: np.random.Generator

    @classmethod
    def for_seed(cls, seed: int) -> ExploreRngs:
        return cls(*(purpose_rng(seed, p) for p in (EXPLORE_GRASP, EXPLORE_PLACE, EXPLORE_MOTION)))


@dataclass
class Tools:
    """Planning tools on one env model: IK on the simulated arm and a scratch-data collision checker."""

    ik: EndEffectorIK
    checker: CollisionChecker

    @classmethod
    def for_env(cls, env: JuicerEnv, config: ExploreConfig) -> Tools:
        return cls(env.make_ik(config.ik), CollisionChecker(env.model, env.robot))


class SkillContext:
    """One episode's view of the env for the skills: names → bodies and poses, plans → control steps."""

    def __init__(
        self, env: JuicerEnv, controller: Controller, tools: Tools, rngs: ExploreRngs, config: ExploreConfig
    ):
        self.env, self.ctl, self.rngs, self.config = env, controller, rngs, config
        self.ik, self.checker = tools.ik, tools.checker
        self.robot = env.robot
        self.scale = float(getattr(env.task_impl, "scale", 1.0))
        self.fps = float(env.options.fps)
        self.bounds = env.robot.sim_ranges[:-1].copy()
        self.g_open = gripper_opening(env.robot, config.open_command[env.robot.gripper.kind])
        self.g_closed = gripper_opening(env.robot, GRIPPER_CLOSED)
        self.home = env.robot.to_sim(np.asarray(env.robot.home, float))
        self.line = CartesianConfig(fps=self.fps, linear_speed=config.linear_speed * self.scale)
        self.timing = TimingConfig(fps=self.fps, max_velocity=config.max_joint_velocity)
        self._grasped_before: set[str] = set()

    # ------------------------------------------------------------ names and geometry
    def state(self) -> EnvState:
        return self.env.state()

    def body(self, name: str) -> int:
        """MuJoCo body id of a state-API name (object or link); unknown names list the scene's."""
        return self.state().link(name).body_id

    def group(self, name: str) -> str:
        """The collision checker's group of a link: its body name without the part prefix."""
        return self.env.model.body(self.body(name)).name[len(PART_PREFIX) :]

    def object_root(self, name: str) -> str:
        """The state-API name of the object a link belongs to."""
        return self.state().link(name).object

    def pose(self, name: str) -> np.ndarray:
        link = self.state().link(name)
        return make_pose(link.position, link.rotation)

    def mesh(self, name: str) -> trimesh.Trimesh:
        """A link's colliding geometry in its body frame, read from the model as it is now."""
        return body_mesh(self.env.model, self.body(name), colliding_only=True)

    def tcp(self) -> np.ndarray:
        site = self.env.data.site(self.env._tcp_site)
        return make_pose(site.xpos.copy(), site.xmat.reshape(3, 3).copy())

    def q_now(self) -> np.ndarray:
        return self.ctl.q_now()

    def seeds(self) -> list[np.ndarray]:
        """IK seeds: the arm where it is, then at home."""
        return [self.q_now()[:-1], self.home[:-1]]

    def candidate_rng(self, link: str) -> np.random.Generator:
        """What `link`'s grasp candidates are drawn with. With `canonical_grasps`, the first grasp of each
        link draws from one fixed seed, so its candidates are the same in the link's frame in every
        episode and the preferred one is the same grasp wherever the link lies; retries (and diverse
        sampling) draw fresh ones from the episode's grasp stream."""
        first = link not in self._grasped_before
        self._grasped_before.add(link)
        if self.config.canonical_grasps and first:
            return purpose_rng(0, EXPLORE_GRASP)
        return self.rngs.grasp

    def grasp_config(self, articulated: bool, pinch: bool = False) -> GraspConfig:
        """This episode's grasp settings: widths the open hand straddles, a sampled pre-grasp distance;
        an articulated part's approaches from the side too, with `pinch` the second try's settings."""
        cfg = self.config
        gap = open_gap(self.robot, cfg.open_command[self.robot.gripper.kind])
        grasp = replace(
            cfg.grasp,
            max_width=gap - cfg.jaw_margin,
            pregrasp_distance=float(self.rngs.grasp.uniform(*cfg.pregrasp)) * self.scale,
        )
        if not articulated:
            return grasp
        grasp = replace(grasp, max_from_down=cfg.articulated_max_from_down)
        if not pinch:
            return grasp
        return replace(
            grasp,
            n_points=cfg.articulated_points,
            max_tilt=cfg.articulated_max_tilt,
            tcp_setback=cfg.articulated_setback,
        )

    # ------------------------------------------------------------ contacts
    def robot_contacts(self) -> tuple[int, bool]:
        """(contacts between the robot and anything else, whether the gripper is commanded closed)."""
        data, robot = self.env.data, self.env.robot_geoms
        n = data.ncon
        geoms = data.contact.geom[:n]
        touching = int(np.sum(robot[geoms[:, 0]] != robot[geoms[:, 1]])) if n else 0
        return touching, bool(self.ctl.command()[-1] <= self.g_closed + 0.25 * (self.g_open - self.g_closed))

    # ------------------------------------------------------------ planning and playing
    def plan_free(self, q_from: np.ndarray, q_to: np.ndarray, gripper: float, query: CollisionQuery):
        """A collision-free, time-parametrised joint path (arm only) between two arm configurations.

        Raises:
            PlanningFailed: no path (or an endpoint is in collision).
        """
        self.checker.sync(self.env.data)

        def valid(q):
            return self.checker.is_valid(np.append(q, gripper), query)

        seed = int(self.rngs.motion.integers(2**31))
        planner = JointPlanner(self.bounds, valid, replace(self.config.planner, seed=seed))
        # A measured configuration may sit a hair past a soft joint limit; the planner's space is closed.
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        path = planner.plan(np.clip(q_from, lo, hi), np.clip(q_to, lo, hi)).path
        return time_parametrize(path, self.timing)

    def line_to(
        self, goal: np.ndarray, q_from: np.ndarray | None = None, truncate: bool = False
    ) -> np.ndarray:
        """Arm joints along a straight tcp line from `q_from` (default: where the arm is) to `goal`."""
        q_from = self.q_now()[:-1] if q_from is None else q_from
        return cartesian_segment(self.ik, q_from, goal, self.line, truncate=truncate)

    def play(self, arm: np.ndarray, gripper: float) -> None:
        """Play arm waypoints with a fixed gripper target."""
        if len(arm):
            self.ctl.play(with_gripper(arm, gripper))

    def set_gripper(self, target: float) -> None:
        """Move the gripper target to `target` over `gripper_seconds`, the arm held where it is commanded."""
        command = self.ctl.command()
        if abs(command[-1] - target) < 1e-9:
            return
        steps = max(2, int(round(self.config.gripper_seconds * self.fps)))
        self.ctl.play(gripper_segment(command[:-1], command[-1], target, steps))

    def hold(self, seconds: float) -> None:
        self.ctl.hold(seconds)
