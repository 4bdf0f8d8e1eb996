"""Scripted experts: the registry, a fast success check, and the per-robot × task success rate."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from lerobot_juicer.datagen.experts.pick_and_insert import EXPERTS, make_expert
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.datagen.recording.recorder import record_episode
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.envs.tasks import tasks_of
from lerobot_juicer.testing.assembly_states import put_at_assembled_pose
from lerobot_juicer.transforms import pose_distance


def _run(task: str, robot: str, seed: int, **kw):
    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    expert = make_expert(task, **kw)
    return (
        env,
        expert,
        record_episode(env, expert, seed=seed, max_steps=int(env.task_impl.episode_seconds * 30)),
    )


def test_registry_covers_the_tasks_and_rejects_unknown_ones():
    assert set(tasks_of("assembly")) <= set(EXPERTS)
    with pytest.raises(ValueError, match="peg_in_hole.*one_leg|one_leg.*peg_in_hole"):
        make_expert("sofa")


@pytest.mark.parametrize("seed", [0, 1])
def test_expert_inserts_the_peg_on_so100(seed):
    env, expert, episode = _run("peg_in_hole", "so100", seed)
    assert episode.success, episode.metadata
    actions = np.array([f.action for f in episode.frames])
    real = env.robot.real_ranges
    assert np.all(actions >= real[:, 0] - 1e-9) and np.all(actions <= real[:, 1] + 1e-9)
    assert 0.0 < expert.planning_time < 30.0


def test_expert_is_reproducible_under_a_seed_and_noise_changes_the_motion():
    _, _, a = _run("peg_in_hole", "so100", 0)
    _, _, b = _run("peg_in_hole", "so100", 0)
    first = np.array([f.action for f in a.frames[:120]])
    assert np.allclose(first, np.array([f.action for f in b.frames[:120]]))
    _, _, c = _run("peg_in_hole", "so100", 0, noise=0.05)
    assert len(c.frames) != len(a.frames) or not np.allclose(first, [f.action for f in c.frames[:120]])


def _planned_grasp(env, expert, seed: int) -> np.ndarray:
    env.reset(seed=seed)
    expert.reset(env, np.random.default_rng(seed))
    return expert._plan.held.tcp_from_part


def test_canonical_grasp_is_the_same_across_episodes_and_random_grasps_are_not():
    """Demonstrations to learn from take one grasp (a person's habit); exploration may take any."""
    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
    spread = {}
    for choice in ("canonical", "random"):
        expert = make_expert("peg_in_hole", grasp_choice=choice)
        tcps = [np.linalg.inv(_planned_grasp(env, expert, seed)) for seed in range(5)]  # tcp in peg frame
        spread[choice] = max(pose_distance(a, b)[0] for a in tcps for b in tcps)
        if choice == "canonical":
            heights = [t[2, 3] for t in tcps]
            assert max(heights) - min(heights) < 0.001  # the hand meets the peg at one height
            assert max(pose_distance(a, b)[1] for a in tcps for b in tcps) < np.deg2rad(15)
    assert spread["canonical"] < 0.6 * spread["random"], spread
    with pytest.raises(ValueError, match="canonical.*random"):
        make_expert("peg_in_hole", grasp_choice="nearest")


@pytest.mark.slow
@pytest.mark.parametrize(("robot", "seed"), [("so100", 0), ("panda", 1)])
def test_the_expert_turns_a_caught_leg_home_with_re_grasps(robot, seed):
    """With threads, the leg let go in the socket's mouth is grasped from above and turned, let go and
    grasped again, until its thread is seated; the episode ends with it released. (Panda seed 0 needs a
    single twist: its wrist turns the short remainder its thread leaves in one grasp; seed 1 needs three.)"""
    env = JuicerEnv(task="one_leg", robot=robot, obs_type="state", task_options={"screw": True})
    seconds = type(env.task_impl).time_limit(screw=True)
    episode = record_episode(env, make_expert("one_leg"), seed=seed, max_steps=int(seconds * 30))
    assert episode.success, episode.metadata
    assert env.task_impl.threads.seated(env.data, "leg", "tabletop")
    gripper = np.array([f.action[-1] for f in episode.frames])
    closed = gripper < 0.5 * (gripper.max() + gripper.min())
    grasps = int(np.sum(closed[1:] & ~closed[:-1]))
    assert grasps >= 3, grasps  # the pick, then at least two twists
    assert not closed[-1]


@pytest.mark.parametrize("robot", ["so100", "panda"])
def test_the_open_hand_leaves_a_turned_leg_with_its_fingers_off_the_leg_top(robot):
    """After a twist the open hand backs off along the leg's axis until the fingertips, as the model
    builds them, are past the leg's top (Panda), or, where the arm runs out of reach first (an SO-100
    pointing straight down), slides out between its jaws: either way no pad is left around the leg's top."""
    from lerobot_juicer.datagen.experts.pick_and_insert.screw import _back_off, _clearing_distance
    from lerobot_juicer.datagen.experts.pick_and_insert.workspace import Tools, Workspace
    from lerobot_juicer.datagen.experts.primitives.grasp import end_grasps
    from lerobot_juicer.envs.naming import ROBOT_PREFIX
    from lerobot_juicer.testing.legged_table_states import stand_leg_over_socket

    env = JuicerEnv(task="one_leg", robot=robot, obs_type="state", task_options={"screw": True})
    env.reset(seed=0)
    stand_leg_over_socket(env)
    config = make_expert("one_leg").config
    ws = Workspace(env, config, Tools.for_env(env, config), np.random.default_rng(0))
    inward_part = np.array([0.0, 0.0, -1.0])  # the leg stands z up, its lower end in the socket
    world_from_leg = ws.part_pose("leg")
    inward, axis_point = world_from_leg[:3, :3] @ inward_part, world_from_leg[:3, 3]
    top = float(np.max((ws.vertices @ world_from_leg[:3, :3].T + axis_point) @ -inward))
    model, data = env.model, env.data
    pads = [
        i
        for i in range(model.ngeom)
        if model.geom(i).name.startswith(ROBOT_PREFIX) and model.geom(i).name.endswith(("jaw", "finger"))
    ]
    grid = np.stack(np.meshgrid(*[np.linspace(-1, 1, 5)] * 3), -1).reshape(-1, 3)  # points through a pad box
    rises, slides = 0, 0
    for depth in config.screw.grasp_depths:
        for grasp in end_grasps(ws.caster, "leg", inward_part, depth, env.robot, config.grasp, 12):
            tcp = grasp.tcp_target(world_from_leg)
            q_end = ws.ik.reach(tcp, [ws.q_now()[:-1]])
            if q_end is None:
                continue
            path = _back_off(ws, q_end, inward, _clearing_distance(ws, inward_part, grasp), grasp.width)
            risen = float((tcp[:3, 3] - ws.ik.pose(path[-1])[:3, 3]) @ inward)
            rises += risen >= _clearing_distance(ws, inward_part, grasp) - 1e-3
            slides += risen < _clearing_distance(ws, inward_part, grasp) - 1e-3
            data.qpos[env._qadr] = np.append(path[-1], ws.g_open)
            mujoco.mj_forward(model, data)
            for i in pads:
                points = data.geom_xpos[i] + (grid * model.geom_size[i]) @ data.geom_xmat[i].reshape(3, 3).T
                height = (points - axis_point) @ -inward
                radial = np.linalg.norm(np.cross(points - axis_point, inward), axis=1)
                around_top = (height < top - axis_point @ -inward + config.screw.tip_clearance - 2e-3) & (
                    radial < grasp.width / 2 + 1e-3
                )
                assert not np.any(around_top), (robot, depth, risen)
    assert rises + slides >= 6, (rises, slides)
    assert (rises > 0) if robot == "panda" else (slides > 0), (rises, slides)


@pytest.mark.slow
def test_a_leg_the_thread_misses_is_picked_and_inserted_again():
    """Panda seed 2 lets the leg go leaning 13° on the socket's rim, past the thread's 10° catch: the
    expert picks it again from where it lies, inserts it, and screws it home."""
    env = JuicerEnv(task="one_leg", robot="panda", obs_type="state", task_options={"screw": True})
    expert = make_expert("one_leg")
    seconds = type(env.task_impl).time_limit(screw=True)
    episode = record_episode(env, expert, seed=2, max_steps=int(seconds * 30))
    assert episode.success, episode.metadata
    assert expert._reinserts == 1


def test_insertion_stops_to_re_aim_at_each_height_and_still_succeeds():
    """A part that keeps turning in the jaws on the way down is re-aimed just above its parent."""
    from dataclasses import replace

    from lerobot_juicer.datagen.experts.pick_and_insert import TASK_CONFIGS, PickAndInsertExpert

    calls = []

    class Recorded(PickAndInsertExpert):
        def _descend(self, heights):
            calls.append(tuple(round(h, 4) for h in heights))
            return super()._descend(heights)

    env = JuicerEnv(task="peg_in_hole", robot="so100", obs_type="state")
    expert = Recorded(replace(TASK_CONFIGS["peg_in_hole"], reaim_heights=(0.02, 0.01)))
    episode = record_episode(env, expert, seed=0, max_steps=int(env.task_impl.episode_seconds * 30))
    assert episode.success, episode.metadata
    pre = round(expert.config.placement.approach_distance, 4)  # the pre-place pose, first
    assert calls == [(pre, 0.02, 0.01), (0.02, 0.01), (0.01,)]


def _stretched_arm_mjcf(tmp_path, robot, factor: float = 1.15):
    """The built-in arm's MJCF with the upper arm and the forearm `factor` times as long."""
    from lerobot_juicer.envs.robots import build_robot_spec

    spec = build_robot_spec(robot)
    for link, child in (("shoulder_lift", "elbow_flex"), ("elbow_flex", "wrist_flex")):
        spec.body(child).pos = spec.body(child).pos * factor
        for geom in spec.body(link).geoms:
            geom.fromto = geom.fromto * factor
    path = tmp_path / f"{robot.name}_stretched.xml"
    path.write_text(spec.to_xml())
    return path


def test_the_expert_plans_with_the_arm_the_env_simulates(tmp_path):
    """With --env.robot_model, the experts' IK (and the env's ee IK) solve on that MJCF, not the built-in arm."""
    from lerobot_juicer.datagen.experts.peg_waypoints import GRASP_ROTATION
    from lerobot_juicer.envs.ik import EndEffectorIK
    from lerobot_juicer.transforms import make_pose

    robot = ROBOTS["so100"]
    env = JuicerEnv(
        task="peg_in_hole",
        robot="so100",
        obs_type="state",
        robot_model=str(_stretched_arm_mjcf(tmp_path, robot)),
    )
    expert = make_expert("peg_in_hole")
    # Seed 1: at seed 0 the canonical grasp's fingers, on this longer arm, nudge the peg over on the way
    # down (the built-in arm's plan misses the peg altogether on seeds 0-2).
    episode = record_episode(env, expert, seed=1, max_steps=int(env.task_impl.episode_seconds * 30))
    assert episode.success, episode.metadata

    def reached(q_arm):
        """The tcp pose the simulated (stretched) arm takes at these arm joints."""
        env.data.qpos[env._qadr[:-1]] = q_arm
        mujoco.mj_forward(env.model, env.data)
        site = env.data.site("robot/tcp")
        return make_pose(site.xpos, site.xmat.reshape(3, 3))

    env.reset(seed=0)
    home = env.data.qpos[env._qadr].copy()
    builtin = EndEffectorIK(robot, config=expert.config.ik)  # the built-in arm's kinematics
    hole = env.part_poses()["hole_block"][0]
    for height in (0.06, 0.1):
        target = make_pose(hole + [0.0, 0.0, height], GRASP_ROTATION)
        q = expert.ik.reach(target, [home[:-1]])
        assert q is not None
        assert pose_distance(reached(q), target)[0] < 2e-3
        # The env's own ee IK agrees, and the built-in arm's answer lands centimetres off in this one.
        q_env = env.ik.solve(home, target[:3, 3], target[:3, :3])
        assert pose_distance(reached(q_env), target)[0] < 2e-3
        assert pose_distance(reached(builtin.reach(target, [home[:-1]])), target)[0] > 0.01


# Every robot on peg_in_hole and one_leg, no retries, at most one miss: seeds 0-4 (the 80 % target) where
# an episode takes seconds, seeds 0-2 on one_leg, whose 5-DoF episodes take a CPU minute each; square_table,
# four one_leg episodes in a row, only in the sequence test below. The rates over more seeds are
# benchmarks/bench_experts.py's.
SEEDS = {"peg_in_hole": 5, "one_leg": 3}
CELLS = [(robot, task) for task in SEEDS for robot in ROBOTS]


@pytest.mark.slow
@pytest.mark.parametrize(("robot", "task"), CELLS)
def test_expert_success_rate_per_robot_and_task(robot, task):
    env = JuicerEnv(task=task, robot=robot, obs_type="state")
    expert = make_expert(task)
    wins = []
    for seed in range(SEEDS[task]):
        try:
            wins.append(
                record_episode(
                    env, expert, seed=seed, max_steps=int(env.task_impl.episode_seconds * 30)
                ).success
            )
        except PlanningFailed:
            wins.append(False)
    assert wins.count(False) <= 1, f"{task}/{robot}: {wins}"


def _assemble_all_but(env: JuicerEnv, child: str | None = None) -> None:
    for assembly in env.task_impl.assemblies:
        if assembly.child != child:
            put_at_assembled_pose(env, assembly)


def test_a_sequence_with_every_assembly_done_has_nothing_to_plan():
    env = JuicerEnv(task="square_table", robot="so100", obs_type="state")
    env.reset(seed=0)
    _assemble_all_but(env)
    assert env.info()["is_success"]
    with pytest.raises(PlanningFailed, match="every assembly of the task is already done"):
        make_expert("square_table").reset(env, np.random.default_rng(0))


class _LegThatFallsOver:
    """An assembly's expert whose part never goes in: it records when it is planned and is done at once."""

    def __init__(self, index: int, log: list[int]):
        self.index, self.log, self.planning_time = index, log, 0.0

    def reset(self, env, rng) -> None:
        self.log.append(self.index)
        self.planning_time = 1.0

    def act(self, observation) -> None:
        return None


def test_a_sequence_tries_an_assembly_left_undone_again_before_the_next():
    """Legs 1 and 2 out, and every try leaves its leg out: leg 1 is planned twice from where it lies, then
    leg 2 twice, then the episode ends; the planning time of every try is counted."""
    env = JuicerEnv(task="square_table", robot="so100", obs_type="state")
    obs, _ = env.reset(seed=0)
    for assembly in env.task_impl.assemblies[2:]:
        put_at_assembled_pose(env, assembly)
    expert = make_expert("square_table")
    planned: list[int] = []
    expert._experts = [_LegThatFallsOver(i, planned) for i in range(4)]
    expert.reset(env, np.random.default_rng(0))
    assert expert.act(obs) is None
    assert planned == [0, 0, 1, 1]
    assert expert.planning_time == 4.0


@pytest.mark.slow
def test_the_square_table_expert_skips_the_legs_already_in_and_inserts_the_one_left():
    """Legs 1, 3 and 4 stood in their sockets first: the expert skips leg 1, inserts leg 2 past the
    standing legs, and then has nothing left to do (Panda: the SO arms do not yet reach every socket)."""
    env = JuicerEnv(task="square_table", robot="panda", obs_type="state", terminate_on_success=False)
    obs, _ = env.reset(seed=0)
    _assemble_all_but(env, "leg_2")
    assert env.info()["parts_assembled"] == 3
    expert = make_expert("square_table")
    expert.reset(env, np.random.default_rng(0))
    for _ in range(int(env.task_impl.episode_seconds * 30)):
        action = expert.act(obs)
        if action is None:
            break
        obs, _, _, _, info = env.step(action)
    for _ in range(15):
        obs, _, _, _, info = env.step(obs["agent_pos"])
    assert info["is_success"], env.task_impl.unmet(env)
    assert expert._experts[0].planning_time == 0.0  # leg 1's expert was never started
    assert expert._experts[1].planning_time > 0.0


def _bottleneck_parts(env, episode) -> list[str]:
    """What each automatic bottleneck of `episode` is, in order: "<part> grasp" for a frame just before the
    jaws close on a part, "<part>" for an insertion's start."""
    from lerobot_juicer.datagen.annotation.flags import (
        AUTO_ANNOTATION,
        _grasped_part,
        propose_episode_bottlenecks,
    )

    cfg = AUTO_ANNOTATION[env.task]
    states = np.stack([f.sim_state for f in episode.frames])
    gripper = np.array([f.action[-1] for f in episode.frames])
    marks = propose_episode_bottlenecks(env, states, gripper, cfg)
    insertions = propose_episode_bottlenecks(env, states, gripper, replace(cfg, grasp_parts=()))
    parts = [a.child for a in env.task_impl.assemblies]  # insertions are found in this order
    out = []
    for mark in marks:
        if mark in insertions:
            out.append(parts[insertions.index(mark)])
        else:
            window = states[mark : mark + cfg.frames_before_close + cfg.grasp_contact_frames]
            out.append(f"{_grasped_part(env, window, tuple(parts))} grasp")
    return out


@pytest.mark.slow
def test_the_round_table_expert_stands_the_leg_in_the_hub_and_sets_the_base_on_it():
    """Two pick-and-inserts with different grasps in one episode: the leg held across its middle and
    stood stud first into the hub, then the base held by its knob and lowered onto the leg. Seed 3's base
    is reachable only by a grasp leaning away from the arm, the one an SO-100 can hold over the leg."""
    env, expert, episode = _run("round_table", "so100", 3)
    assert episode.success, env.task_impl.unmet(env)
    assert env.info()["parts_assembled"] == 2
    leg, base = expert._experts
    assert leg.config.grasp != base.config.grasp and base.config.reaim_heights == ()
    # JUICER's 3 bottlenecks: the leg's grasp and the two insertions (the base's grasp is not one).
    assert _bottleneck_parts(env, episode) == ["leg grasp", "leg", "base"]


@pytest.mark.slow
def test_the_lamp_expert_stands_the_rolling_bulb_in_the_socket_and_sets_the_shade_over_it():
    """The bulb lying on its side is held across its middle and stood stud first into the cap's socket;
    then the shade is taken by its finial and set down over the bulb, where it rests on the cap's rim."""
    env, expert, episode = _run("lamp", "so100", 0)
    assert episode.success, env.task_impl.unmet(env)
    assert env.info()["parts_assembled"] == 2
    bulb, shade = expert._experts
    assert bulb.config.grasp != shade.config.grasp and shade.config.reaim_heights == ()
    # JUICER's lamp bottlenecks but its base's grasp (the base is not picked here): 4 of its 5.
    assert _bottleneck_parts(env, episode) == ["bulb grasp", "bulb", "shade grasp", "shade"]


@pytest.mark.slow
def test_the_screwed_lamp_expert_turns_the_bulb_home_and_places_the_shade_once():
    """Only the bulb has a thread: its expert twists it home with re-grasps; the shade's sets it down and
    is done (a shade has nothing to turn, so it is not picked up again as an uncaught part would be)."""
    env = JuicerEnv(task="lamp", robot="so100", obs_type="state", task_options={"screw": True})
    expert = make_expert("lamp")
    episode = record_episode(
        env, expert, seed=0, max_steps=int(type(env.task_impl).time_limit(screw=True) * 30)
    )
    assert episode.success, env.task_impl.unmet(env)
    assert env.task_impl.describe(env)["threads"][0]["turns"] > 1.0
    bulb, shade = expert._experts
    assert bulb._twists > 1 and shade._twists == 0 and shade._reinserts == 0
    # The twists' re-grasps of the seated bulb are not bottlenecks: the same four as without the thread.
    assert _bottleneck_parts(env, episode) == ["bulb grasp", "bulb", "shade grasp", "shade"]
