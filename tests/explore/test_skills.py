"""Exploration skills on the primitives: each action kind moves what it names, recovery frees the hand."""

import contextlib

import mujoco
import numpy as np
import pytest
import trimesh

from lerobot_juicer.datagen.experts.primitives.geometry import body_mesh, upward_samples
from lerobot_juicer.datagen.experts.primitives.grasp import open_gap
from lerobot_juicer.datagen.experts.primitives.surface_placement import (
    SurfacePlacementConfig,
    drop_pose,
    lowest_first,
    slide_free,
)
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import get_robot
from lerobot_juicer.explore.checks import Holds
from lerobot_juicer.explore.context import ExploreRngs, SkillContext, Tools
from lerobot_juicer.explore.control import Controller, EpisodeOver
from lerobot_juicer.explore.executor import Executor, ExecutorConfig
from lerobot_juicer.explore.sampling import explore_config
from lerobot_juicer.explore.skills import SKILLS, Grasped, grasp_link, recover, steps_for
from lerobot_juicer.explore.tree import ACTION_KINDS, Action, TaskNode
from lerobot_juicer.transforms import make_pose, rotation_about
from tests.explore.scenes import BUTTON_TRAVEL, articulated_env, joint_history, scratch_data, skill_context


def _attempt(ctx, kind: str, check: Holds, **args) -> tuple[bool, str | None]:
    """One leaf with `check`, run by the executor: grasps retried under their own check, then the leaf.
    Whether it held with no stop, and the executor's stop reason."""
    leaf = TaskNode(f"{kind} the {args['link']}", check, action=Action(kind, args))
    executor = Executor(ctx, ExecutorConfig(max_retries=20))
    done = executor.run(leaf)
    return done and executor.stop_reason is None, executor.stop_reason


def _run(ctx, kind: str, check: Holds, **args) -> None:
    done, stop_reason = _attempt(ctx, kind, check, **args)
    assert done, (f"{kind} the {args['link']}", stop_reason)


def test_every_action_kind_has_a_skill_and_unknown_kinds_list_the_choices():
    assert set(SKILLS) == set(ACTION_KINDS)
    with pytest.raises(ValueError, match="pick_place.*press"):
        Action("throw", {"link": "toy"})
    with pytest.raises(ValueError, match="takes arguments pick, place"):
        Action("pick_place", {"pick": "toy"})


def test_open_gap_is_the_distance_between_the_pads_at_the_tcp():
    assert open_gap(get_robot("panda"), 100.0) == pytest.approx(0.08)
    so100 = get_robot("so100")
    assert 0.02 < open_gap(so100, 60.0) < 0.6 * so100.gripper.finger_length
    assert open_gap(so100, 30.0) < open_gap(so100, 60.0)


def test_upward_samples_are_the_top_face_of_a_turned_box():
    box = trimesh.creation.box(extents=(0.04, 0.06, 0.02))
    world = make_pose([0.3, 0.1, 0.01], rotation_about([0, 0, 1], 0.7))
    samples = upward_samples(box, world, 2000, np.random.default_rng(0), 0.95)
    assert 200 < len(samples.points) < 600  # the top is 0.0024 of the box's 0.0088 m² of surface
    assert np.allclose(samples.points[:, 2], 0.02) and np.allclose(samples.normals, [0, 0, 1])
    tilted = make_pose([0, 0, 0], rotation_about([1, 0, 0], 0.5))  # no face within 18° of up
    assert len(upward_samples(box, tilted, 2000, np.random.default_rng(0), 0.95).points) == 0


def test_drop_pose_puts_the_objects_box_bottom_centre_above_the_point():
    vertices = np.array(trimesh.creation.box(extents=(0.1, 0.02, 0.04)).vertices) + [0.03, 0, 0]
    start = make_pose([0.5, 0.2, 0.3], rotation_about([1, 1, 0], 0.4))
    point = np.array([0.4, -0.1, 0.05])
    goal = drop_pose(start, vertices, point, 0.03, 1.1)
    world = vertices @ goal[:3, :3].T + goal[:3, 3]
    lo, hi = world.min(axis=0), world.max(axis=0)
    assert np.allclose((lo + hi)[:2] / 2, point[:2]) and lo[2] == pytest.approx(0.08)
    turn = goal[:3, :3] @ start[:3, :3].T  # a turn about the vertical only
    assert np.allclose(turn[:, 2], [0, 0, 1]) and np.arctan2(turn[1, 0], turn[0, 0]) == pytest.approx(1.1)


def test_central_order_takes_each_height_band_from_its_middle_outward_and_draws_nothing():
    rng = np.random.default_rng(0)
    floor = [[0.30, 0.0, 0.05], [0.32, 0.0, 0.052], [0.36, 0.0, 0.05], [0.28, 0.01, 0.051]]
    rim = [[0.30, 0.0, 0.12], [0.33, 0.05, 0.12]]
    points = np.array(rim + floor)  # floor middle (0.315, 0.0025)
    before = rng.bit_generator.state
    assert lowest_first(points, 0.01, rng, central=True).tolist() == [3, 2, 5, 4, 0, 1]
    assert rng.bit_generator.state == before  # the order is the scene's, not the episode's draws
    shuffled = lowest_first(points, 0.01, rng)
    assert sorted(shuffled[:4].tolist()) == [2, 3, 4, 5] and rng.bit_generator.state != before


def test_a_drop_pose_against_the_mailbox_wall_slides_inside_and_one_that_cannot_fit_is_refused():
    """With the lid open, the package held upright over a floor point 2 cm from the side wall overlaps
    the wall at a turn that fits the box, and clears it slid inward; turned across the box's depth it
    fits nowhere; under the closed lid no slide clears it."""
    env = JuicerEnv(task="mailbox", robot="panda", obs_type="state")
    ctx = skill_context(env, seed=0)
    lid = env.model.joint("part/mailbox/mailbox_lid_hinge")
    env.data.qpos[lid.qposadr[0]] = lid.range[1]
    mujoco.mj_forward(env.model, env.data)
    ctx.checker.sync(env.data)
    mailbox = env.data.body("part/mailbox")
    frame = make_pose(mailbox.xpos.copy(), mailbox.xmat.reshape(3, 3).copy())
    start, vertices = ctx.pose("amazon package"), np.asarray(ctx.mesh("amazon package").vertices)
    floor = upward_samples(ctx.mesh("mailbox"), frame, 2000, np.random.default_rng(0), 0.95).points
    floor = floor[floor[:, 2] < frame[2, 3] + 0.01]
    near_wall = frame[:3, :3] @ [-0.1, 0.0, 0.0] + frame[:3, 3]
    cfg, name = SurfacePlacementConfig(), ctx.group("amazon package")

    def depth(yaw):  # the package's extent across the mailbox (its interior: 0.224 m wide, 0.124 m deep)
        world = vertices @ drop_pose(start, vertices, near_wall, 0.03, yaw)[:3, :3].T
        return np.ptp(world @ frame[:3, :3], axis=0)[1]

    yaws = np.linspace(-np.pi, np.pi, 72, endpoint=False)
    thinnest = yaws[np.argmin([depth(y) for y in yaws])]
    along = drop_pose(start, vertices, near_wall, 0.03, thinnest)
    assert not ctx.checker.part_is_free(name, along)
    found = slide_free(name, along, near_wall, ctx.checker, floor, cfg, ctx.scale)
    assert found is not None
    slid, under = found
    assert ctx.checker.part_is_free(name, slid)
    inward = frame[:3, :3].T @ (slid[:3, 3] - along[:3, 3])
    assert 0.005 < inward[0] < cfg.max_nudge and abs(inward[2]) < 1e-9
    assert np.allclose(under - near_wall, slid[:3, 3] - along[:3, 3])
    across = drop_pose(start, vertices, near_wall, 0.03, thinnest + np.pi / 2)
    assert depth(thinnest + np.pi / 2) > 0.124
    assert slide_free(name, across, near_wall, ctx.checker, floor, cfg, ctx.scale) is None
    env.data.qpos[lid.qposadr[0]] = lid.range[0]
    mujoco.mj_forward(env.model, env.data)
    ctx.checker.sync(env.data)
    assert slide_free(name, along, near_wall, ctx.checker, floor, cfg, ctx.scale) is None
    env.close()


def test_link_meshes_leave_out_visual_geoms(balance_envs):
    env = balance_envs["panda"]
    bus = env.model.body("part/school_bus_toy").id
    full, colliding = body_mesh(env.model, bus), body_mesh(env.model, bus, colliding_only=True)
    assert colliding.extents == pytest.approx([0.048, 0.147, 0.057])  # the box, not its wheels
    assert full.bounds[0][2] < colliding.bounds[0][2]


@pytest.mark.parametrize("robot", ["panda", "so100"])
def test_pick_place_lifts_the_bus_then_lets_go_of_it_over_the_block(balance_envs, robot):
    env = balance_envs[robot]
    ctx = skill_context(env, 0)
    z0 = ctx.state().link("school bus toy").position[2]
    grasp, place = steps_for(Action("pick_place", {"pick": "school bus toy", "place": "red block"}))
    assert not grasp.check(None, ctx.state())
    grasp.run(ctx)
    held = ctx.state()
    assert grasp.check(None, held) and "school bus toy" in held.grasped
    assert held.link("school bus toy").position[2] > z0 + 0.05 * ctx.scale
    start = ctx.ctl.frame_index
    with contextlib.suppress(EpisodeOver):  # the env ends the episode once the bus rests on the block
        place.run(ctx)
    frames = ctx.ctl.frames[start:]
    opening = next(i for i, f in enumerate(frames[1:], 1) if f.action[-1] > frames[i - 1].action[-1])
    data = scratch_data(env, frames[opening].sim_state)  # the moment the hand starts to open
    bus = body_mesh(env.model, env.model.body("part/school_bus_toy").id, colliding_only=True).vertices
    world = (
        bus @ data.body("part/school_bus_toy").xmat.reshape(3, 3).T + data.body("part/school_bus_toy").xpos
    )
    block = ctx.state().link("red block").aabb
    centre = (world.min(axis=0) + world.max(axis=0)) / 2
    assert np.all(centre[:2] >= block[0][:2]) and np.all(centre[:2] <= block[1][:2])  # over the block
    drop = world[:, 2].min() - block[1][2]
    assert 0.015 * ctx.scale < drop < 0.155 * ctx.scale  # ScalingUp's 2-15 cm, scaled
    assert "school bus toy" not in ctx.state().grasped


def _grasp_joints(env, layout: int, exploration: int, sampling: str) -> np.ndarray:
    """The arm's joints once the bus is grasped, in the scene of seed `layout`, with the skills' random
    streams of seed `exploration`."""
    observation, _ = env.reset(seed=layout)
    config = explore_config(sampling)
    ctl = Controller(env, observation, env.task_impl.episode_seconds)
    ctx = SkillContext(env, ctl, Tools.for_env(env, config), ExploreRngs.for_seed(exploration), config)
    grasp_link(ctx, "school bus toy", lift=False)
    assert ctx.candidate_rng("school bus toy") is ctx.rngs.grasp  # a retry draws fresh candidates
    return np.degrees(ctx.q_now()[:-1])


def test_canonical_sampling_grasps_one_scene_the_same_way_whatever_the_exploration_seed(balance_envs):
    env = balance_envs["so100"]
    canonical = [_grasp_joints(env, 3, seed, "canonical") for seed in (7, 8)]
    np.testing.assert_allclose(canonical[0], canonical[1], atol=0.5)
    diverse = [_grasp_joints(env, 3, seed, "diverse") for seed in (7, 8)]
    assert np.abs(diverse[0] - diverse[1]).max() > 5.0  # ScalingUp's draws: another grasp each time


def test_press_pushes_a_button_through_its_travel_and_lets_it_spring_back():
    env = articulated_env("panda")
    ctx = skill_context(env, 0)
    _run(ctx, "press", Holds("check_deactivated", "button"), link="button")
    pressed = joint_history(env, ctx.ctl.frames, "button_box/button_slide")
    assert pressed[0] < 0.1 * BUTTON_TRAVEL and pressed.max() > 0.8 * BUTTON_TRAVEL
    assert Grasped("button")(None, ctx.state()) is False  # pushed, never held


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["panda", "so100"])
def test_open_and_close_slide_the_tray_to_each_end_of_its_travel(robot):
    env = articulated_env(robot)
    ctx = skill_context(env, 0, deadline=600.0)
    _run(ctx, "open", Holds("check_activated", "tray"), link="tray handle")
    _run(ctx, "close", Holds("check_deactivated", "tray"), link="tray handle")
    times = [f.sim_state[0] for f in ctx.ctl.frames]
    assert np.all(np.diff(times) > 0)


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_open_turns_the_lever_up_about_its_hinge_panda():
    env = articulated_env("panda")
    ctx = skill_context(env, 0, deadline=600.0)
    _run(ctx, "open", Holds("check_activated", "lever"), link="lever handle")


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_open_turns_the_lever_up_about_its_hinge_on_most_seeds_so100():
    """A 5-DoF wrist often needs several grasps of the small handle, so some seeds spend the 600 s budget
    (measured on seeds 0-4: 4 of 5 open it, in 130-490 s of simulated time)."""
    env = articulated_env("so100")
    opened = []
    for seed in range(5):
        ctx = skill_context(env, seed, deadline=600.0)
        done, stop_reason = _attempt(ctx, "open", Holds("check_activated", "lever"), link="lever handle")
        opened.append(done)
        assert stop_reason in (None, "time budget of 600 s spent"), stop_reason
    assert sum(opened) >= 3, opened


def test_recover_opens_a_hand_closed_on_nothing_and_backs_off_a_hand_touching_something(balance_envs):
    env = balance_envs["panda"]
    ctx = skill_context(env, 1)
    ctx.set_gripper(ctx.g_closed)
    assert recover(ctx) == "opened the gripper" and ctx.ctl.command()[-1] == pytest.approx(ctx.g_open)
    assert recover(ctx) == "none needed"
    steps_for(Action("grasp", {"link": "school bus toy"}))[0].run(ctx)
    assert Grasped("school bus toy")(None, ctx.state())
    assert recover(ctx) == "backed off to the home pose"
    touching, closed = ctx.robot_contacts()
    assert touching == 0 and not closed
    assert np.abs(ctx.q_now()[:-1] - ctx.home[:-1]).max() < np.deg2rad(3)
