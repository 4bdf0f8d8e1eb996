"""Envs for the exploration tests: the balance task, and a test-only scene of articulated parts.

The articulated scene has one of each joint a skill moves, laid out like the tabletop domains (ScalingUp
metres, scaled by the arm's reach): a tray on a slide toward the robot with a handle in front (a
drawer), a button on a sprung vertical slide (the catapult's), and a lever on a horizontal hinge with a
handle at its end (a lid). It is registered only while an env is built, so no other test sees it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.tasks.base import TASKS, PartInfo, register_task
from lerobot_juicer.envs.tasks.tabletop.base import TabletopTask, source_point
from lerobot_juicer.envs.tasks.tabletop.objects import (
    add_hinge,
    add_link,
    add_object,
    add_primitive,
    add_slide,
)
from lerobot_juicer.explore.context import ExploreConfig, ExploreRngs, SkillContext, Tools
from lerobot_juicer.explore.control import Controller

ALONG_Y = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)  # a cylinder's axis turned from z to y
TRAY_TRAVEL = 0.12
BUTTON_TRAVEL = 0.01
LEVER_RANGE = 1.0
ROOTS = {  # fixed roots in ScalingUp's frame (table top at z = 0.05)
    "slider_box": (0.5, -0.22, 0.09),
    "button_box": (0.45, 0.22, 0.07),
    "lever_post": (0.5, 0.0, 0.11),
}


def _poly(value: float) -> list[float]:
    return [value, 0.0, 0.0]


class Articulated(TabletopTask):
    domain = "explore_test"
    instruction = "operate the tray, the button and the lever"
    episode_seconds = 60.0
    parts = [
        PartInfo("slider_box", "fixture", movable=False, joints=["slider_box/tray_slide"]),
        PartInfo("button_box", "fixture", movable=False, joints=["button_box/button_slide"]),
        PartInfo("lever_post", "fixture", movable=False, joints=["lever_post/lever_hinge"]),
    ]

    def build_objects(self, spec: mujoco.MjSpec, scale: float) -> None:
        s = scale
        box = add_object(spec, "slider_box", free=False)
        add_primitive(box, "box", (0.06, 0.06, 0.04), s)
        tray = add_link(box, "slider_box", "tray", pos=(0, 0, s * 0.052))
        add_slide(tray, "slider_box/tray_slide", (-1, 0, 0), (0, s * TRAY_TRAVEL), damping=_poly(5 * s**2))
        add_primitive(tray, "box", (0.05, 0.05, 0.012), s, mass=0.1)
        handle = add_link(tray, "slider_box", "tray_handle", pos=(-s * 0.07, 0, 0))
        add_primitive(handle, "cylinder", (0.01, 0.03), s, quat=ALONG_Y, mass=0.01)

        housing = add_object(spec, "button_box", free=False)
        add_primitive(housing, "box", (0.03, 0.03, 0.02), s)
        button = add_link(housing, "button_box", "button", pos=(0, 0, s * 0.02))
        add_slide(
            button,
            "button_box/button_slide",
            (0, 0, -1),
            (0, s * BUTTON_TRAVEL),
            stiffness=_poly(50 * s**2),
            springref=-0.003 * s,
            damping=_poly(s**2.5),
        )
        add_primitive(button, "cylinder", (0.015, 0.008), s, pos=(0, 0, 0.008), mass=0.01)

        post = add_object(spec, "lever_post", free=False)
        add_primitive(post, "box", (0.015, 0.02, 0.06), s)
        lever = add_link(post, "lever_post", "lever", pos=(0, 0, s * 0.06))
        add_hinge(
            lever,
            "lever_post/lever_hinge",
            (0, 1, 0),
            (0, LEVER_RANGE),
            damping=_poly(0.02 * s**4),
            frictionloss=0.05 * s**4,
        )
        add_primitive(lever, "box", (0.05, 0.01, 0.006), s, pos=(-0.05, 0, 0), mass=0.02)
        grip = add_link(lever, "lever_post", "lever_handle", pos=(-s * 0.1, 0, 0))
        add_primitive(grip, "cylinder", (0.008, 0.025), s, quat=ALONG_Y, mass=0.01)

    def initial_poses(self, robot, rng, randomness):
        up = np.array([1.0, 0, 0, 0])
        return {name: (source_point(p, self.scale), up) for name, p in ROOTS.items()}

    def conditions(self, state) -> list[bool]:
        return [False]  # never solved: the skills run to their end


def articulated_env(robot: str) -> JuicerEnv:
    register_task("explore_articulated_test", "ExploreArticulatedTest")(Articulated)
    try:
        return JuicerEnv(task="explore_articulated_test", robot=robot, obs_type="state")
    finally:
        TASKS.pop("explore_articulated_test")


def skill_context(env: JuicerEnv, seed: int, deadline: float | None = None) -> SkillContext:
    """A freshly reset env's skill context (the episode's random streams from `seed`)."""
    observation, _ = env.reset(seed=seed)
    config = ExploreConfig()
    controller = Controller(env, observation, deadline or env.task_impl.episode_seconds)
    return SkillContext(env, controller, Tools.for_env(env, config), ExploreRngs.for_seed(seed), config)


def scratch_data(env: JuicerEnv, sim_state: np.ndarray) -> mujoco.MjData:
    """A recorded simulation state on a data of its own (the env's own data untouched), forwarded."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    data = mujoco.MjData(env.model)
    mujoco.mj_setState(env.model, data, sim_state[: mujoco.mj_stateSize(env.model, spec)], spec)
    mujoco.mj_forward(env.model, data)
    return data


def joint_history(env: JuicerEnv, frames, joint: str) -> np.ndarray:
    """The named joint's position in every recorded frame."""
    adr = env.model.joint("part/" + joint).qposadr[0]
    return np.array([scratch_data(env, frame.sim_state).qpos[adr] for frame in frames])
