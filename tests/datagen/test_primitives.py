"""The 6-DoF primitives: planning, collision checking, grasp sampling, placement and motions."""

import time
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from lerobot_juicer.datagen.experts.primitives.collision import (
    FINGERS,
    CollisionChecker,
    CollisionQuery,
    HeldPart,
)
from lerobot_juicer.datagen.experts.primitives.geometry import RayCaster, handle_mesh, part_mesh
from lerobot_juicer.datagen.experts.primitives.grasp import (
    SUPPORT_MARGIN,
    GraspConfig,
    clear_of_support,
    end_grasps,
    feasible_grasps,
    grasp_candidates,
    spun_into_arm_plane,
)
from lerobot_juicer.datagen.experts.primitives.motions import (
    CartesianConfig,
    JointMotion,
    cartesian_segment,
    joint_motion_poses,
)
from lerobot_juicer.datagen.experts.primitives.placement import (
    Placement,
    PlacementConfig,
    goal_part_poses,
    insertion_axis,
    leading_end,
    placement_poses,
    reaimed_placement,
)
from lerobot_juicer.datagen.experts.primitives.planner import (
    JointPlanner,
    PlannerConfig,
    TimingConfig,
    densify,
    time_parametrize,
)
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.tasks.assembly import Assembly, Symmetry, rotation_cosine
from lerobot_juicer.envs.tasks.peg_in_hole import PEG_HALF
from lerobot_juicer.transforms import make_pose, pose_from_quat, rotation_about


@pytest.fixture(scope="module")
def peg_env():
    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
    env.reset(seed=0)
    return env


@pytest.fixture(scope="module")
def checker(peg_env):
    checker = CollisionChecker(peg_env.model, peg_env.robot)
    checker.sync(peg_env.data)
    return checker


@pytest.fixture(scope="module")
def ik(peg_env):
    from lerobot_juicer.datagen.experts.pick_and_insert import ExpertConfig

    return peg_env.make_ik(ExpertConfig().ik)  # the experts' IK settings


def _wall(gap: bool):
    """2-D unit square with a wall at x = 0.5, optionally with a gap at y > 0.8."""

    def valid(q):
        in_wall = abs(q[0] - 0.5) < 0.05
        return not (in_wall and (not gap or q[1] < 0.8))

    return valid


BOX = np.array([[0.0, 1.0], [0.0, 1.0]])


# ---------------------------------------------------------------- planner
def test_planner_finds_a_path_through_the_gap_and_every_interpolated_state_is_valid():
    valid = _wall(gap=True)
    cfg = PlannerConfig(time_limit=1.0, seed=1, check_step=0.004)
    path = JointPlanner(BOX, valid, cfg).plan([0.1, 0.1], [0.9, 0.1]).path
    assert np.allclose(path[0], [0.1, 0.1]) and np.allclose(path[-1], [0.9, 0.1])
    # The planner promises validity at half its check step; a finer look may catch a corner it clipped
    # between checks (it did once under load), so the test asks exactly what is promised.
    assert all(valid(q) for q in densify(path, cfg.check_step / 2))
    assert max(q[1] for q in path) > 0.8  # it went through the gap


def test_planner_stops_after_its_iteration_budget_and_fails_on_an_impossible_goal():
    cfg = PlannerConfig(max_iterations=2000, attempts=2)
    with pytest.raises(PlanningFailed, match="no valid path in 2 × 2000 iterations"):
        JointPlanner(BOX, _wall(gap=False), cfg).plan([0.1, 0.1], [0.9, 0.1])
    with pytest.raises(PlanningFailed, match="goal configuration in collision"):
        JointPlanner(BOX, _wall(gap=True), cfg).plan([0.1, 0.1], [0.5, 0.1])
    with pytest.raises(ValueError, match="RRTConnect"):
        JointPlanner(BOX, _wall(gap=True), PlannerConfig(planner="nope"))
    with pytest.raises(ValueError, match="max_iterations"):
        PlannerConfig(max_iterations=0)


def test_planner_time_cap_still_stops_a_query_whose_budget_is_unbounded():
    cfg = PlannerConfig(max_iterations=10**12, attempts=1, time_limit=0.3)
    begin = time.perf_counter()
    with pytest.raises(PlanningFailed, match="no valid path"):
        JointPlanner(BOX, _wall(gap=False), cfg).plan([0.1, 0.1], [0.9, 0.1])
    assert time.perf_counter() - begin < cfg.time_limit + 1.0


def _slow_wall(q):
    """The wall with a gap, costing about 0.1 ms a check: a loaded machine's validity function."""
    deadline = time.perf_counter() + 1e-4
    while time.perf_counter() < deadline:
        pass
    return _wall(gap=True)(q)


def test_seeded_queries_repeat_exactly_in_one_process_whatever_the_machine_load():
    """OMPL is reseeded per query and stops on iterations, so earlier queries and speed change nothing."""
    cfg = PlannerConfig(seed=7, check_step=0.004)

    def plan(valid, seed=7):
        return JointPlanner(BOX, valid, replace(cfg, seed=seed)).plan([0.1, 0.1], [0.9, 0.1]).path

    first = plan(_wall(gap=True))
    others = [plan(_wall(gap=True), seed) for seed in (8, 9, 10)]
    again = plan(_slow_wall)  # after other queries, with checks ~10× slower
    np.testing.assert_array_equal(first, again)
    assert any(len(o) != len(first) or not np.allclose(o, first) for o in others)  # the seed matters


def test_arm_plan_in_the_scene_is_collision_free(peg_env, checker, ik):
    """From home to a pose just above the far side of the hole block, checked at every 5 mrad."""
    home = peg_env.data.qpos[peg_env._qadr].copy()
    hole = pose_from_quat(*peg_env.part_poses()["hole_block"])[:3, 3]
    down = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    q_goal = ik.reach(make_pose(hole + [0.0, 0.0, 0.06], down), [home[:-1]])
    assert q_goal is not None
    gripper = home[-1]

    def valid(q):
        return checker.is_valid(np.append(q, gripper))

    bounds = peg_env.robot.sim_ranges[:-1]
    path = JointPlanner(bounds, valid, PlannerConfig(seed=0)).plan(home[:-1], q_goal).path
    assert all(valid(q) for q in densify(path, 0.005))
    timing = TimingConfig(max_velocity=1.0)
    samples = time_parametrize(path, timing)
    assert np.allclose(samples[-1], q_goal)
    assert np.max(np.abs(np.diff(samples, axis=0))) * timing.fps <= timing.max_velocity + 1e-6
    assert all(valid(q) for q in samples)


def test_time_parametrisation_limits_speed_and_starts_slow():
    path = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, 2.0]])
    timing = TimingConfig(fps=30, max_velocity=0.8, max_acceleration=1.5)
    q = time_parametrize(path, timing)
    speed = np.max(np.abs(np.diff(np.vstack([path[:1], q]), axis=0)), axis=1) * timing.fps
    assert speed.max() <= timing.max_velocity + 1e-6
    assert speed[0] < 0.1 and np.allclose(q[-1], path[-1])


# ---------------------------------------------------------------- collision checking
def test_collision_checker_carries_the_held_part_and_ignores_the_grip(peg_env, checker, ik):
    peg = pose_from_quat(*peg_env.part_poses()["peg"])
    down = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    tcp = make_pose(peg[:3, 3] + [0.0, 0.0, 0.06], down)
    q = ik.reach(tcp, [peg_env.data.qpos[peg_env._qadr][:-1]])
    assert q is not None
    q_full = np.append(q, 0.0)
    assert checker.is_valid(q_full)
    # A part held 20 cm below the tcp goes through the table: a collision of the held part.
    low = HeldPart("peg", make_pose([0.0, 0.0, 0.2]))
    assert ("peg", "world") in {tuple(sorted(p)) for p in checker.collisions(q_full, CollisionQuery(low))}
    # Held between the jaws: the fingers touch it, and that is the grip, not a collision.
    between = HeldPart("peg", make_pose([0.0, 0.0, 0.0]))
    assert checker.is_valid(q_full, CollisionQuery(between))
    # Checking never moves the simulation, and the scratch scene forgets a carried part afterwards.
    assert np.allclose(peg_env.part_poses()["peg"][0], peg[:3, 3])
    checker.set_configuration(q_full)
    assert np.allclose(checker.data.body("part/peg").xpos, peg[:3, 3])


# ---------------------------------------------------------------- geometry and grasps
def test_part_mesh_matches_the_geoms(peg_env):
    mesh = part_mesh(peg_env.model, "peg")
    assert np.allclose(mesh.bounds, [np.negative(PEG_HALF), PEG_HALF])
    leg_env = JuicerEnv(task="one_leg", robot="so100", obs_type="state")
    leg = part_mesh(leg_env.model, "leg")
    assert leg.is_watertight and np.isclose(leg.bounds[1, 2], 0.035)


def _grasps(env, seed):
    caster = RayCaster(part_mesh(env.model, "peg"))
    return grasp_candidates(caster, "peg", env.robot, np.random.default_rng(seed), GraspConfig(n_points=200))


def test_grasp_sampling_is_deterministic_under_a_seed_and_differs_across_seeds(peg_env):
    a, b, c = _grasps(peg_env, 0), _grasps(peg_env, 0), _grasps(peg_env, 1)
    assert len(a) > 20
    assert all(np.array_equal(x.part_from_tcp, y.part_from_tcp) for x, y in zip(a, b, strict=True))
    assert not np.allclose(a[0].part_from_tcp, c[0].part_from_tcp)


def test_round_part_grasps_spun_about_the_axis_land_in_a_5dof_arms_plane():
    """Turning a grasp of a lying leg about the leg's own axis keeps it a grasp and can meet the arm's plane."""
    env = JuicerEnv(task="one_leg", robot="so100", obs_type="state")
    env.reset(seed=0)
    world_from_leg = pose_from_quat(*env.part_poses()["leg"])
    caster = RayCaster(part_mesh(env.model, "leg"))
    sampled = grasp_candidates(caster, "leg", env.robot, np.random.default_rng(0), GraspConfig(n_points=300))
    spun = spun_into_arm_plane(sampled, world_from_leg)
    assert 0.5 * len(sampled) < len(spun) / 2 <= len(sampled)  # two turns per grasp that has them
    down = [-(world_from_leg @ g.part_from_tcp)[2, 2] for g in spun]
    assert all(first >= second for first, second in zip(down[::2], down[1::2], strict=True))
    centre = world_from_leg[:3, 3]
    lateral = np.cross([0.0, 0.0, 1.0], [centre[0], centre[1], 0.0] / np.hypot(*centre[:2]))

    def out_of_plane(g):
        return abs(((world_from_leg @ g.part_from_tcp)[:3, 2]) @ lateral)

    assert np.median([out_of_plane(g) for g in sampled]) > 0.2
    assert max(out_of_plane(g) for g in spun) < 1e-6
    for original in sampled[:20]:  # a turn about z keeps the distance to the axis and the height along it
        for g in spun_into_arm_plane([original], world_from_leg):
            for a, b in (
                (g.part_from_tcp[:3, 3], original.part_from_tcp[:3, 3]),
                (g.contact, original.contact),
            ):
                assert np.isclose(np.hypot(*a[:2]), np.hypot(*b[:2])) and np.isclose(a[2], b[2])
            assert np.isclose(g.part_from_tcp[2, 2], original.part_from_tcp[2, 2])
            assert g.width == original.width


def _deepest_finger_overlap(checker, q, part: str) -> float:
    """m the fingers overlap `part` at arm joints `q` with the gripper open as for a grasp (0: apart)."""
    checker.set_configuration(q)
    mujoco.mj_collision(checker.model, checker.data)
    n = checker.data.ncon
    deepest = 0.0
    for (g1, g2), d in zip(checker.data.contact.geom[:n], checker.data.contact.dist[:n], strict=True):
        if {checker._group_of_geom[g1], checker._group_of_geom[g2]} == {FINGERS, part}:
            deepest = max(deepest, -float(d))
    return deepest


def test_the_open_fingers_at_a_grasp_touch_the_part_without_plunging_into_it():
    """Koch over the lamp's lying bulb (seed 5): unbounded, the first feasible grasps had a finger 9 mm
    inside the glass, which shoved the bulb away as the hand came down; bounded, none overlaps it by more
    than `GraspConfig.touch_depth`."""
    from lerobot_juicer.datagen.experts.pick_and_insert import ExpertConfig
    from lerobot_juicer.datagen.experts.primitives.grasp import GRIPPER_OPEN, gripper_opening

    env = JuicerEnv(task="lamp", robot="koch", obs_type="state")
    env.reset(seed=5)
    checker = CollisionChecker(env.model, env.robot)
    checker.sync(env.data)
    ik = env.make_ik(ExpertConfig().ik)
    world_from_bulb = pose_from_quat(*env.part_poses()["bulb"])
    cfg = GraspConfig(n_points=400)
    sampled = grasp_candidates(
        RayCaster(part_mesh(env.model, "bulb")), "bulb", env.robot, np.random.default_rng(0), cfg
    )
    sampled = spun_into_arm_plane(sampled, world_from_bulb)
    g_open = gripper_opening(env.robot, GRIPPER_OPEN[env.robot.gripper.kind])
    home = env.robot.to_sim(np.asarray(env.robot.home, float))[:-1]

    def overlaps(grasp_cfg: GraspConfig) -> list[float]:
        kept = feasible_grasps(sampled, world_from_bulb, ik, checker, [home], grasp_cfg, limit=12)
        return [_deepest_finger_overlap(checker, np.append(fg.q_grasp, g_open), "bulb") for fg in kept]

    unbounded, bounded = overlaps(replace(cfg, touch_depth=np.inf)), overlaps(cfg)
    assert max(unbounded) > 0.005
    assert bounded and max(bounded) <= cfg.touch_depth


def _lowest_finger_corner(grasp, world_from_part, gripper) -> float:
    """Height of the lowest corner of the two fingertips' boxes, from the grasp's world pose."""
    pose = world_from_part @ grasp.part_from_tcp
    closing, normal, approach, tcp = pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3]
    tip = tcp + approach * gripper.tips_past_tcp
    corners = [
        tip
        + i * normal * gripper.finger_width / 2
        + j * closing * (grasp.width / 2 + gripper.finger_thickness)
        for i in (-1, 1)
        for j in (-1, 1)
    ]
    return min(c[2] for c in corners)


def test_grasps_set_back_to_clear_the_support_keep_their_contacts_and_lift_the_fingertips_off_it():
    """The Panda's long fingers over one_leg's lying leg: most sampled setbacks put the fingertips below
    the table; set back, each grasp keeps its contact line and its fingertips stop above the table."""
    env = JuicerEnv(task="one_leg", robot="panda", obs_type="state")
    env.reset(seed=0)
    world_from_leg = pose_from_quat(*env.part_poses()["leg"])
    mesh = part_mesh(env.model, "leg")
    support = float(np.min(world_from_leg[:3, :3] @ mesh.vertices.T + world_from_leg[:3, 3:], axis=1)[2])
    cfg = GraspConfig(n_points=1500)
    sampled = grasp_candidates(RayCaster(mesh), "leg", env.robot, np.random.default_rng(0), cfg)
    gripper = env.robot.gripper
    below = [g for g in sampled if _lowest_finger_corner(g, world_from_leg, gripper) < support]
    assert len(below) > len(sampled) / 3
    cleared = clear_of_support(sampled, world_from_leg, env.robot, cfg, support)
    moved = [g for g in cleared if not any(g is o for o in sampled)]
    assert moved and len(cleared) < len(sampled)  # some set back, some needing too much dropped
    for g in cleared:
        assert _lowest_finger_corner(g, world_from_leg, gripper) >= support + SUPPORT_MARGIN - 1e-9
        assert g.setback <= cfg.tcp_setback[1] * gripper.finger_length + 1e-12
    by_contact = {tuple(np.round(g.contact, 9)): g for g in sampled}
    for g in moved:
        original = by_contact[tuple(np.round(g.contact, 9))]
        assert g.setback > original.setback and g.width == original.width
        assert np.allclose(g.part_from_tcp[:3, :3], original.part_from_tcp[:3, :3])


def test_a_standing_round_part_is_held_leaning_away_from_the_arm_or_towards_it():
    """round_table's base stands on its stud: a 5-DoF arm's grasp of its knob, turned into the arm's
    plane, may lean either way, and both are offered (which one is reachable differs between the pick
    beside the arm and the place over a standing leg)."""
    env = JuicerEnv(task="round_table", robot="so100", obs_type="state")
    env.reset(seed=3)
    world_from_base = pose_from_quat(*env.part_poses()["base"])
    caster = RayCaster(part_mesh(env.model, "base"))
    sampled = grasp_candidates(caster, "base", env.robot, np.random.default_rng(0), GraspConfig(n_points=400))
    tilted = [g for g in sampled if -(world_from_base @ g.part_from_tcp)[2, 2] < np.cos(np.deg2rad(15.0))]
    spun = spun_into_arm_plane(tilted, world_from_base)
    assert len(spun) == 2 * len(tilted) > 0
    centre = world_from_base[:3, 3]
    radial = np.array([*centre[:2], 0.0]) / np.hypot(*centre[:2])
    lean = np.array([(world_from_base @ g.part_from_tcp)[:3, 2] @ radial for g in spun])
    assert np.all(lean[::2] * lean[1::2] < 0)  # each pair: one leans outwards, the other inwards
    down = np.array([-(world_from_base @ g.part_from_tcp)[2, 2] for g in spun])
    assert np.allclose(down[::2], down[1::2], atol=1e-6)


def test_a_grasp_with_a_handle_takes_the_part_by_that_geom_only():
    """The lamp's shade: drawn anywhere, some grasps take it elsewhere (its wall, its spokes: a finger
    inside the shade, where the bulb goes); drawn on its finial, every contact line lies within the finial."""
    from lerobot_juicer.envs.tasks.lamp import FINIAL, FINIAL_HALF, FINIAL_RADIUS

    env = JuicerEnv(task="lamp", robot="so100", obs_type="state")
    env.reset(seed=0)
    caster = RayCaster(part_mesh(env.model, "shade"))
    finial = env.model.geom(FINIAL)
    centre = finial.pos  # the finial in the shade's frame

    def inside_finial(g) -> bool:
        offset = g.contact - centre
        return abs(offset[2]) <= FINIAL_HALF + 1e-6 and np.hypot(*offset[:2]) <= FINIAL_RADIUS + 1e-6

    anywhere = grasp_candidates(
        caster, "shade", env.robot, np.random.default_rng(0), GraspConfig(n_points=1500)
    )
    assert any(not inside_finial(g) for g in anywhere)
    handle = handle_mesh(env.model, "shade", FINIAL)
    held = grasp_candidates(
        caster, "shade", env.robot, np.random.default_rng(0), GraspConfig(n_points=300), surface=handle
    )
    assert held and all(inside_finial(g) for g in held)
    with pytest.raises(
        ValueError, match="part 'shade' has no geom 'knob' to hold it by; its named geoms: finial"
    ):
        handle_mesh(env.model, "shade", "knob")


def test_grasps_are_antipodal_and_put_the_fixed_jaw_on_the_face(peg_env):
    g = peg_env.robot.gripper
    for grasp in _grasps(peg_env, 3)[:30]:
        closing = grasp.part_from_tcp[:3, 0]
        axis = int(np.argmax(np.abs(closing)))  # a box is squeezed between two opposite faces
        assert abs(closing[axis]) >= GraspConfig().antipodal_cos and axis < 2  # 14 mm sides, not 50 mm
        assert np.isclose(grasp.width, 2 * PEG_HALF[axis] / abs(closing[axis]), atol=1e-6)
        fixed_face = grasp.part_from_tcp[:3, 3] - closing * g.closed_gap / 2
        assert np.isclose(abs(fixed_face[axis]), PEG_HALF[axis] + GraspConfig().jaw_clearance, atol=1.5e-3)


def test_a_part_of_overlapping_primitives_is_grasped_only_on_faces_a_jaw_reaches_from_outside():
    """round_table's leg: a cylinder with a ring of boxes over its top end (the socket). Each box's bottom
    face lies on the cylinder's top, inside the leg, and with the box's top it looked like a 12 mm pinch
    along the leg's axis, which the jaws cannot make (they met the leg's side instead and pushed it)."""
    env = JuicerEnv(task="round_table", robot="panda", obs_type="state")
    caster = RayCaster(part_mesh(env.model, "leg"))
    inner = np.array(
        [[0.0, 0.0, 0.0], [0.0, 0.0, 0.017], [0.0065, 0.0, 0.024]]
    )  # body, below and in the wall
    outer = np.array([[0.0, 0.0, 0.024], [0.0, 0.0, 0.04], [0.009, 0.0, 0.0]])  # the bore, beyond, beside
    assert caster.inside(inner).all() and not caster.inside(outer).any()
    grasps = grasp_candidates(caster, "leg", env.robot, np.random.default_rng(0), GraspConfig(n_points=1500))
    assert len(grasps) > 50
    along_axis = [g for g in grasps if abs(g.part_from_tcp[2, 0]) > 0.5]  # closing (tcp x) along the leg
    assert along_axis == []
    # Across the leg: its diameter, over the cosine of the closing's largest tilt from the contact normals.
    assert max(g.width for g in grasps) <= 0.016 / GraspConfig().antipodal_cos + 1e-4


def test_placement_puts_the_part_at_the_assembled_pose_for_each_symmetry(peg_env):
    assembly = peg_env.task_impl.assemblies[0]
    parent = pose_from_quat(*peg_env.part_poses()["hole_block"])
    goals = goal_part_poses(assembly, parent)
    assert len(goals) == 4  # a square peg fits four ways
    part_from_tcp = make_pose([0.0, 0.0, 0.02], rotation_about([1, 0, 0], np.pi))
    cfg = PlacementConfig(release_height=0.0)
    for goal in goals:
        place, pre = placement_poses(goal, part_from_tcp, insertion_axis(assembly, parent), cfg)
        part_at_place = place @ np.linalg.inv(part_from_tcp)
        assert np.allclose(part_at_place[:3, 3], parent[:3, 3] + [0.0, 0.0, PEG_HALF[2]])
        assert np.allclose(pre[:3, 3] - place[:3, 3], [0.0, 0.0, cfg.approach_distance])


def test_a_5dof_arm_turns_a_long_part_into_its_plane_about_the_end_that_goes_in():
    """round_table's leg held 5 cm above its stud's tip by a hand 1.5 degrees out of an SO-100's plane:
    turned into the plane about its middle the tip misses the hub's centre by more than the hub's 0.75 mm
    play; turned about the tip, the tip stays on the axis."""
    env = JuicerEnv(task="round_table", robot="so100", obs_type="state")
    env.reset(seed=0)
    assembly = env.task_impl.assemblies[0]
    parent = pose_from_quat(*env.part_poses()["tabletop"])
    axis = insertion_axis(assembly, parent)
    vertices = np.asarray(part_mesh(env.model, "leg").vertices)
    goal = goal_part_poses(assembly, parent)[0]
    radial = goal[:3, 3] * [1.0, 1.0, 0.0] / np.linalg.norm(goal[:2, 3])
    lateral = np.cross([0.0, 0.0, 1.0], radial)
    down_tilted = rotation_about(lateral, np.pi) @ rotation_about(radial, np.deg2rad(1.5))
    world_tcp = make_pose(goal[:3, 3] + 0.01 * lateral, down_tilted)  # the hand beside the leg's middle
    part_from_tcp = np.linalg.inv(goal) @ world_tcp
    planned = Placement(world_tcp, world_tcp, np.zeros(5), np.zeros(5))
    goal_tip = leading_end(vertices, goal, axis)

    def tip_miss(cfg: PlacementConfig) -> float:
        place, _ = reaimed_placement(assembly, parent, part_from_tcp, planned, env.robot, cfg, vertices)
        tip = leading_end(vertices, place @ np.linalg.inv(part_from_tcp), axis) - axis * cfg.release_height
        return float(np.linalg.norm(tip - goal_tip))

    assert tip_miss(PlacementConfig()) > 0.00075
    assert tip_miss(PlacementConfig(pivot_at_leading_end=True)) < 1e-6


def test_a_plain_rod_goes_in_either_end_first_and_is_approached_from_above_both_ways():
    """A cylinder flipped end over end is the same part: both count, and both are pushed in from above."""
    rod = Assembly("leg", "tabletop", (0.0, 0.0, 0.04), symmetry=Symmetry.CYLINDER)
    parent = make_pose([0.2, 0.05, 0.01], np.eye(3))
    goals = goal_part_poses(rod, parent)
    ups = np.array([g[2, 2] for g in goals])
    assert np.isclose(ups, 1.0).sum() == np.isclose(ups, -1.0).sum() == len(goals) // 2
    flipped = goals[int(np.argmin(ups))]
    part_from_tcp = make_pose([0.0, 0.01, 0.0], rotation_about([1, 0, 0], np.pi / 2))
    cfg = PlacementConfig(release_height=0.003)
    place, pre = placement_poses(flipped, part_from_tcp, insertion_axis(rod, parent), cfg)
    assert np.allclose(pre[:3, 3] - place[:3, 3], [0.0, 0.0, cfg.approach_distance])
    assert np.allclose((place @ np.linalg.inv(part_from_tcp))[:3, 3], [0.2, 0.05, 0.05 + 0.003])
    q_flipped = np.zeros(4)
    mujoco.mju_mat2Quat(q_flipped, flipped[:3, :3].flatten())
    assert rotation_cosine(q_flipped, np.array([1.0, 0, 0, 0]), Symmetry.CYLINDER) > 0.999
    assert rotation_cosine(q_flipped, np.array([1.0, 0, 0, 0]), Symmetry.AXIAL) < -0.999


# ---------------------------------------------------------------- motions
def test_revolute_motion_traces_an_arc_about_the_axis():
    origin, axis = np.array([0.3, 0.1, 0.2]), np.array([0.0, 0.0, 1.0])
    start = make_pose(origin + [0.1, 0.0, 0.05], rotation_about([1, 0, 0], 0.3))
    motion = JointMotion("revolute", tuple(axis), np.pi / 2, tuple(origin))
    poses = joint_motion_poses(start, motion, 20)
    radii = [np.linalg.norm((p[:3, 3] - origin)[:2]) for p in poses]
    assert np.allclose(radii, 0.1) and np.allclose([p[2, 3] for p in poses], start[2, 3])
    assert np.allclose(poses[-1][:3, 3], origin + [0.0, 0.1, 0.05])  # a quarter turn, counter-clockwise
    assert np.allclose(poses[-1][:3, :3], rotation_about(axis, np.pi / 2) @ start[:3, :3])
    angles = np.unwrap([np.arctan2(*(p[:3, 3] - origin)[1::-1]) for p in poses])
    assert np.all(np.diff(angles) > 0)


def test_a_revolute_motion_with_a_lead_advances_one_pitch_per_turn_along_its_axis():
    """A screw's motion: the hand turns about the axis and follows the thread along it."""
    origin, down = np.array([0.2, 0.05, 0.0]), np.array([0.0, 0.0, -1.0])
    start = make_pose(origin + [0.004, 0.0, 0.08], rotation_about([1, 0, 0], np.pi))
    pitch = 0.0094
    motion = JointMotion("revolute", tuple(down), 1.5 * np.pi, tuple(origin), lead=pitch / (2 * np.pi))
    poses = joint_motion_poses(start, motion, 30)
    drop = start[2, 3] - np.array([p[2, 3] for p in poses])
    assert np.isclose(drop[-1], 0.75 * pitch) and np.all(np.diff(drop) >= 0)
    radii = [np.linalg.norm((p[:3, 3] - origin)[:2]) for p in poses]
    assert np.allclose(radii, 0.004)
    assert np.allclose(poses[-1][:3, :3], rotation_about(down, 1.5 * np.pi) @ start[:3, :3])
    flat = joint_motion_poses(start, replace(motion, lead=0.0), 30)
    assert np.allclose([p[2, 3] for p in flat], start[2, 3])


def test_end_grasps_come_down_the_axis_onto_the_free_end_across_the_diameter():
    """The grasps that turn a standing leg: approach along the leg, contacts `depth` below its top."""
    env = JuicerEnv(task="one_leg", robot="so100", obs_type="state")
    caster = RayCaster(part_mesh(env.model, "leg"))
    depth, g = 0.012, env.robot.gripper
    for inward in ((0.0, 0.0, -1.0), (0.0, 0.0, 1.0)):
        grasps = end_grasps(caster, "leg", np.array(inward), depth, env.robot, GraspConfig(), 8)
        assert len(grasps) == 8
        closings = np.array([gr.part_from_tcp[:3, 0] for gr in grasps])
        for grasp in grasps:
            assert np.allclose(grasp.part_from_tcp[:3, 2], inward)  # approach along the axis
            assert np.isclose(grasp.part_from_tcp[:3, 0] @ inward, 0.0)
            assert np.isclose(grasp.width, 2 * 0.008, atol=1e-4)  # across the leg's diameter
            assert np.isclose(grasp.contact @ np.array(inward), -0.035 + depth, atol=1e-4)
            assert np.allclose(grasp.contact[:2], 0.0, atol=1e-6)  # centred on the axis
            fixed = grasp.part_from_tcp[:3, 3] - grasp.part_from_tcp[:3, 0] * g.closed_gap / 2
            side = fixed - grasp.contact
            side -= np.array(inward) * (side @ np.array(inward))
            assert np.isclose(np.linalg.norm(side), 0.008 + GraspConfig().jaw_clearance, atol=1e-4)
        assert np.abs(closings @ closings[0]).min() < 0.1  # the yaws go round the axis


def test_end_grasps_take_the_width_at_the_contact_line_not_the_widest_part():
    """round_table's base turned by its knob (Ø14 mm) above a Ø56 mm disc: the jaw goes where the knob's
    side is; a contact line in the disc, wider than the gripper takes, gives no grasp."""
    env = JuicerEnv(task="round_table", robot="so100", obs_type="state")
    caster = RayCaster(part_mesh(env.model, "base"))
    down = np.array([0.0, 0.0, -1.0])  # the stud goes in downwards: grasped from the knob's top
    on_knob = end_grasps(caster, "base", down, 0.012, env.robot, GraspConfig(), 8)
    assert len(on_knob) == 8
    assert all(np.isclose(g.width, 0.014, atol=1e-4) for g in on_knob)
    assert end_grasps(caster, "base", down, 0.022, env.robot, GraspConfig(), 8) == []  # in the disc
    assert end_grasps(caster, "base", down, 0.05, env.robot, GraspConfig(), 8) == []  # past its end


def test_prismatic_motion_traces_a_line_with_fixed_orientation():
    start = make_pose([0.2, 0.0, 0.1], rotation_about([0, 1, 0], 0.5))
    poses = joint_motion_poses(start, JointMotion("prismatic", (0.0, 2.0, 0.0), 0.08), 10)
    offsets = np.array([p[:3, 3] - start[:3, 3] for p in poses])
    assert np.allclose(offsets[:, [0, 2]], 0.0) and np.isclose(offsets[-1, 1], 0.08)
    assert all(np.allclose(p[:3, :3], start[:3, :3]) for p in poses)
    with pytest.raises(ValueError, match="revolute"):
        joint_motion_poses(start, JointMotion("helical", (0, 0, 1), 1.0), 5)


def test_cartesian_segment_follows_a_straight_line(peg_env, ik):
    q0 = peg_env.data.qpos[peg_env._qadr][:-1]
    start = ik.pose(q0)
    goal = start.copy()
    goal[:3, 3] += [0.03, 0.0, -0.04]  # in the arm's vertical plane: a 5-DoF arm keeps its orientation
    q = cartesian_segment(ik, q0, goal, CartesianConfig(linear_speed=0.05))
    pts = np.array([ik.pose(x)[:3, 3] for x in q])
    direction = (goal[:3, 3] - start[:3, 3]) / np.linalg.norm(goal[:3, 3] - start[:3, 3])
    rel = pts - start[:3, 3]
    off_line = rel - np.outer(rel @ direction, direction)
    assert np.max(np.linalg.norm(off_line, axis=1)) < 2e-3
    assert np.linalg.norm(pts[-1] - goal[:3, 3]) < 2e-3
    unreachable = goal.copy()
    unreachable[:3, 3] = [1.0, 0.0, 0.5]
    with pytest.raises(PlanningFailed):
        cartesian_segment(ik, q0, unreachable, CartesianConfig())


def test_grasp_finger_contact_is_allowed_only_when_asked(peg_env, checker):
    assert frozenset((FINGERS, "peg")) in CollisionQuery.allowing(None, ("peg", FINGERS)).allowed
