"""LeRobot env types: `--env.type=juicer_assembly` and `--env.type=juicer_tabletop`.

Features are derived from the robot and the cameras, so what a policy trained on our simulated data
expects is exactly what the same robot's real follower produces (`observation.state`, `action`,
`observation.images.<camera>`). This module stays light: MuJoCo loads only when envs are created.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from lerobot_juicer.envs.registration import gym_id
from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.envs.scene import CAMERAS
from lerobot_juicer.envs.tasks import get_task_class
from lerobot_juicer.envs.tasks.tabletop.base import domain_tasks

TOY_SPLITS = ("train", "test")
OBS_TYPES = ("pixels_agent_pos", "state", "pixels_agent_pos_environment_state")
ACTION_SPACES = ("joint", "ee")
EE_ACTION_NAMES = [
    "x",
    "y",
    "z",
    "rot6d_0",
    "rot6d_1",
    "rot6d_2",
    "rot6d_3",
    "rot6d_4",
    "rot6d_5",
    "gripper.pos",
]


def camera_randomization(robot) -> dict:
    """ScalingUp's front-camera ranges (±0.1 / 0.2 / 0.1 m, fovy 35–50°), the offsets scaled to the arm."""
    from lerobot_juicer.envs.tasks.tabletop.base import layout_scale

    s = layout_scale(robot)
    return {"front_offset": (0.1 * s, 0.2 * s, 0.1 * s), "front_fovy": (35.0, 50.0)}


@dataclass
class JuicerEnvConfig(EnvConfig):
    """Fields and features both env types share; a subclass says which tasks its `task` field names."""

    family: ClassVar[str]
    # Robot: so100, so101, koch (LeRobot's followers' units) or panda (the papers' 7-DoF arm).
    robot: str = "so100"
    # joint: absolute joint targets in real units; ee: tcp xyz + 6-D rotation + gripper via IK.
    action_space: str = "joint"
    # pixels_agent_pos (cameras + joints), state (joints + object poses, no rendering), or both.
    obs_type: str = "pixels_agent_pos"
    fps: int = 30
    # Camera image size; both cameras share it (LeRobot's diffusion needs equal shapes).
    observation_height: int = 224
    observation_width: int = 224
    # Size of `render()`, the frames of lerobot-eval's videos (as LeRobot's pusht/aloha envs), apart from
    # the observations: a state-only or 64 px policy's rollouts are still shown at this size.
    visualization_height: int = 224
    visualization_width: int = 224
    # Initial-state randomness of the objects: low, med or high.
    randomness: str = "low"
    # Seconds per episode; None uses the task's default.
    episode_seconds: float | None = None
    shadows: bool = False
    # Domain randomization (sim-to-real): lighting, colours, camera position noise (m); `randomize_camera`
    # moves the front camera and redraws its field of view over ScalingUp's ranges (scaled to the arm).
    randomize_lighting: bool = False
    randomize_colors: bool = False
    camera_jitter: float = 0.0
    randomize_camera: bool = False
    render_mode: str = "rgb_array"
    # Path of an MJCF replacing the built-in arm (e.g. a MuJoCo Menagerie model with joints, actuators,
    # a `tcp` site and a `wrist` camera named as LeRobot's motors); None uses the built-in model.
    robot_model: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def task_names(self) -> list[str]:
        """The registered tasks this config runs (one, or a domain's several)."""
        raise NotImplementedError

    def task_options(self, task: str) -> dict:
        """Options of the task's constructor that this config sets."""
        return {}

    def __post_init__(self):
        tasks = self.task_names()  # unknown names fail here, listing the valid ones
        robot = get_robot(self.robot)
        if self.action_space not in ACTION_SPACES:
            raise ValueError(
                f"unknown action_space {self.action_space!r}; choose one of: {', '.join(ACTION_SPACES)}"
            )
        if self.obs_type not in OBS_TYPES:
            raise ValueError(f"unknown obs_type {self.obs_type!r}; choose one of: {', '.join(OBS_TYPES)}")
        if self.observation_height <= 0 or self.observation_width <= 0:
            raise ValueError("observation_height and observation_width must be positive")
        if self.visualization_height <= 0 or self.visualization_width <= 0:
            raise ValueError("visualization_height and visualization_width must be positive")
        n_action = len(robot.motor_names) if self.action_space == "joint" else len(EE_ACTION_NAMES)
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(n_action,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(robot.motor_names),)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE}
        if self.obs_type != "state":
            for cam in CAMERAS:
                self.features[f"pixels/{cam}"] = PolicyFeature(
                    type=FeatureType.VISUAL, shape=(self.observation_height, self.observation_width, 3)
                )
                self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"
        if self.obs_type != "pixels_agent_pos":
            names = {t: tuple(get_task_class(t).environment_state_names()) for t in tasks}
            if len(set(names.values())) > 1:
                sizes = {t: len(n) for t, n in names.items()}
                raise ValueError(
                    f"environment_state differs between these tasks (their objects; sizes {sizes}); with "
                    f"obs_type={self.obs_type} run tasks that share their objects (one domain), or use "
                    "obs_type=pixels_agent_pos"
                )
            self.features["environment_state"] = PolicyFeature(
                type=FeatureType.ENV, shape=(len(names[tasks[0]]),)
            )
            self.features_map["environment_state"] = OBS_ENV_STATE

    @property
    def package_name(self) -> str:
        return "lerobot_juicer.envs"

    def single_task(self) -> str:
        """The one task of a config that names one; commands that make one task's data ask for it."""
        tasks = self.task_names()
        if len(tasks) > 1:
            raise ValueError(
                f"--env.task={self.task} names {len(tasks)} tasks ({', '.join(tasks)}); this command runs one "
                "task at a time: run it once per task (lerobot-eval runs them all)"
            )
        return tasks[0]

    def suite_of(self, task: str) -> str:
        """The group `create_envs` puts `task` in (a suite, as LeRobot's LIBERO suites)."""
        return self.type

    @property
    def gym_id(self) -> str:
        return gym_id(get_task_class(self.single_task()).gym_name)

    def max_steps_of(self, task: str) -> int:
        seconds = self.episode_seconds or get_task_class(task).time_limit(**self.task_options(task))
        return int(round(seconds * self.fps))

    @property
    def max_episode_steps(self) -> int:
        return self.max_steps_of(self.single_task())

    def sim_kwargs(self, task: str | None = None, **overrides) -> dict:
        """Keyword arguments of `JuicerEnv` for this config: the one place a config becomes an env."""
        task = task or self.single_task()
        kwargs = {
            "task": task,
            "robot": self.robot,
            "action_space": self.action_space,
            "obs_type": self.obs_type,
            "image_size": (self.observation_height, self.observation_width),
            "visualization_size": (self.visualization_height, self.visualization_width),
            "fps": self.fps,
            "randomness": self.randomness,
            "task_options": self.task_options(task),
            "shadows": self.shadows,
            "domain_randomization": {
                "lighting": self.randomize_lighting,
                "colors": self.randomize_colors,
                "camera_jitter": self.camera_jitter,
                **(camera_randomization(get_robot(self.robot)) if self.randomize_camera else {}),
            },
            "render_mode": self.render_mode,
            "robot_model": self.robot_model,
        }
        return {**kwargs, **overrides}

    def gym_kwargs_of(self, task: str) -> dict:
        """What `gym.make(<task's gym id>, ...)` gets (the task itself is in the gym id)."""
        kwargs = self.sim_kwargs(task, max_episode_steps=self.max_steps_of(task))
        del kwargs["task"]
        return kwargs

    @property
    def gym_kwargs(self) -> dict:
        """What LeRobot's `make_env` passes to `gym.make(self.gym_id, ...)`."""
        return self.gym_kwargs_of(self.single_task())

    def create_envs(
        self, n_envs: int, use_async_envs: bool = False
    ) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """{suite: {task index: VectorEnv of n_envs}}: every task in `task`, numbered in its suite in the
        order given, so `lerobot-eval` reports success per task."""
        if n_envs < 1:
            raise ValueError(f"n_envs must be at least 1, got {n_envs}")
        env_cls = gym.vector.AsyncVectorEnv if use_async_envs and n_envs > 1 else gym.vector.SyncVectorEnv
        extra = {"context": "forkserver"} if env_cls is gym.vector.AsyncVectorEnv else {}
        out: dict[str, dict[int, gym.vector.VectorEnv]] = {}
        for task in self.task_names():
            env_id, kwargs = gym_id(get_task_class(task).gym_name), self.gym_kwargs_of(task)

            def make_one(env_id=env_id, kwargs=kwargs):
                return gym.make(env_id, disable_env_checker=self.disable_env_checker, **kwargs)

            tasks = out.setdefault(self.suite_of(task), {})
            tasks[len(tasks)] = env_cls(
                [make_one] * n_envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **extra
            )
        return out

    def generation_kwargs(self, task: str | None = None) -> dict:
        """The generators' env for `task` (default: the config's one task): driven in joint space (experts
        and policies command joint targets), ending on success; the recorded action space is converted
        afterwards."""
        return self.sim_kwargs(task, action_space="joint", terminate_on_success=True)

    def dataset_features(self, use_video: bool = True) -> dict[str, dict]:
        """LeRobotDataset features for recordings of this env: the real follower's schema."""
        robot = get_robot(self.robot)
        names = robot.feature_names
        action_names = names if self.action_space == "joint" else EE_ACTION_NAMES
        features: dict[str, dict] = {
            ACTION: {"dtype": "float32", "shape": (len(action_names),), "names": list(action_names)},
            OBS_STATE: {"dtype": "float32", "shape": (len(names),), "names": list(names)},
        }
        if self.obs_type != "state":
            for cam in CAMERAS:
                features[f"{OBS_IMAGES}.{cam}"] = {
                    "dtype": "video" if use_video else "image",
                    "shape": (self.observation_height, self.observation_width, 3),
                    "names": ["height", "width", "channels"],
                    "info": {"is_depth_map": False},
                }
        if self.obs_type != "pixels_agent_pos":
            # The tasks of one config share their objects (checked in __post_init__).
            env_names = get_task_class(self.task_names()[0]).environment_state_names()
            features[OBS_ENV_STATE] = {"dtype": "float32", "shape": (len(env_names),), "names": env_names}
        return features


@EnvConfig.register_subclass("juicer_assembly")
@dataclass
class JuicerAssemblyEnvConfig(JuicerEnvConfig):
    """JUICER's assembly world: `task` is one of `peg_in_hole`, `one_leg`, `round_table`, `lamp`,
    `square_table`, or a comma-separated list of them for `lerobot-eval` (one vector env per task, numbered
    in the order given; their `environment_state` sizes differ, so a list needs obs_type=pixels_agent_pos)."""

    family: ClassVar[str] = "assembly"
    # Task name(s): peg_in_hole, one_leg, round_table, lamp, square_table, or a comma-separated list.
    task: str | None = "peg_in_hole"
    # Total clearance between a part and its socket, metres (1–2 mm is tight).
    clearance: float = 0.0015
    # Parts go in only as they are turned, as FurnitureSim's threads (one_leg, round_table, lamp,
    # square_table); false: straight insertion.
    screw: bool = False

    def task_names(self) -> list[str]:
        names = [t.strip() for t in (self.task or "").split(",")]
        for name in names:
            get_task_class(name, self.family)  # an unknown name lists the choices
        repeated = sorted({t for t in names if names.count(t) > 1})
        if repeated:
            raise ValueError(f"--env.task names {', '.join(repeated)} more than once")
        return names

    def task_options(self, task: str) -> dict:
        return {"clearance": self.clearance, "screw": self.screw}


@EnvConfig.register_subclass("juicer_tabletop")
@dataclass
class JuicerTabletopEnvConfig(JuicerEnvConfig):
    """ScalingUp's language tabletop world. `task` is a domain (balance, catapult, transport, mailbox,
    drawer), a task (`drawer_crayon_box_top`) or a comma-separated list of both; `create_envs` returns one
    vector env per task, grouped by domain as LeRobot's LIBERO suites do, so `lerobot-eval` reports
    success per task."""

    family: ClassVar[str] = "tabletop"
    task: str | None = "balance"
    # transport's toys: the 22 training shapes or the 8 held-out ones.
    toy_split: str = "train"
    # Evaluation of language following: each task is described to the policy by the instruction of the
    # task this many places after it in `task` (cyclically); its success check stays its own. 0: its own.
    instruction_shift: int = 0

    def __post_init__(self):
        if self.toy_split not in TOY_SPLITS:
            raise ValueError(f"unknown toy_split {self.toy_split!r}; choose one of: {', '.join(TOY_SPLITS)}")
        super().__post_init__()
        n = len(self.task_names())
        if self.instruction_shift % n == 0 and self.instruction_shift:
            raise ValueError(
                f"--env.instruction_shift={self.instruction_shift} describes each of the {n} tasks of "
                f"--env.task={self.task} by its own instruction; pick a shift that is not a multiple of {n}"
                + (" (and several tasks, e.g. a domain such as drawer)" if n == 1 else "")
            )

    def described_as(self, task: str) -> str:
        """The task whose instruction describes `task` to the policy (itself unless `instruction_shift`)."""
        tasks = self.task_names()
        return tasks[(tasks.index(task) + self.instruction_shift) % len(tasks)]

    def sim_kwargs(self, task: str | None = None, **overrides) -> dict:
        kwargs = super().sim_kwargs(task, **overrides)
        if self.instruction_shift and "instruction" not in overrides:
            kwargs["instruction"] = get_task_class(self.described_as(kwargs["task"])).instruction
        return kwargs

    def generation_kwargs(self, task: str | None = None) -> dict:
        if self.instruction_shift:
            raise ValueError(
                "--env.instruction_shift labels episodes with another task's instruction; it is for "
                "lerobot-eval only: generate data with --env.instruction_shift=0"
            )
        return super().generation_kwargs(task)

    def task_names(self) -> list[str]:
        return domain_tasks(self.task or "")

    def task_options(self, task: str) -> dict:
        return {k: v for k, v in {"toy_split": self.toy_split}.items() if k in get_task_class(task).options}

    def suite_of(self, task: str) -> str:
        return get_task_class(task).domain
