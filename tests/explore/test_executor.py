"""Verify & retry: failed nodes recover and retry without resetting, labels tile the episode, seeds replay."""

import pickle

import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.explore.checks import Holds
from lerobot_juicer.explore.context import ExploreConfig, ExploreRngs, SkillContext, Tools
from lerobot_juicer.explore.control import Controller
from lerobot_juicer.explore.executor import Executor, ExecutorConfig, ExploreProducer
from lerobot_juicer.explore.oracle import plan_for
from lerobot_juicer.explore.sampling import explore_config
from lerobot_juicer.explore.tree import Action, TaskNode

BUS = "part/school_bus_toy"


class KnockAway(Controller):
    """The first time the gripper starts to close, the bus is slid away along the table (someone
    knocks it aside), so that the hand closes on nothing."""

    def __init__(self, env, observation, deadline, shift):
        super().__init__(env, observation, deadline)
        self.shift = np.asarray(shift, float)
        self.knocked_at: int | None = None

    def play(self, targets):
        targets = np.atleast_2d(targets)
        if self.knocked_at is None and len(targets) > 1 and targets[-1, -1] < targets[0, -1] - 1e-6:
            joint = self.env.model.joint(BUS)
            self.env.data.qpos[joint.qposadr[0] : joint.qposadr[0] + 3] += self.shift
            self.env.data.qvel[joint.dofadr[0] : joint.dofadr[0] + 6] = 0.0
            mujoco.mj_forward(self.env.model, self.env.data)
            self.knocked_at = self.frame_index
        super().play(targets)


def _execute(env, seed, retry=True, controller=Controller, **kw):
    observation, _ = env.reset(seed=seed)
    config = ExploreConfig()
    ctl = controller(env, observation, env.task_impl.episode_seconds, **kw)
    ctx = SkillContext(env, ctl, Tools.for_env(env, config), ExploreRngs.for_seed(seed), config)
    executor = Executor(ctx, ExecutorConfig(retry=retry))
    return executor, executor.run(plan_for(env.task, env.state())), ctl


def _check_tiling(segments, n_frames):
    """Pre-order segments: the root spans the episode, children lie in order inside their parent."""
    assert segments[0]["start"] == 0 and segments[0]["end"] == n_frames
    for i, seg in enumerate(segments):
        assert 0 <= seg["start"] <= seg["end"] <= n_frames
        parent = next(s for s in reversed(segments[:i]) if s["depth"] < seg["depth"]) if i else None
        if parent is not None:
            assert parent["depth"] == seg["depth"] - 1
            assert parent["start"] <= seg["start"] and seg["end"] <= parent["end"]
        siblings = [s for s in segments[i + 1 :] if s["depth"] <= seg["depth"]]
        if siblings and siblings[0]["depth"] == seg["depth"]:
            assert seg["end"] <= siblings[0]["start"]


@pytest.mark.parametrize("robot", ["panda", pytest.param("so100", marks=pytest.mark.slow)])
def test_a_grasp_that_closes_on_nothing_is_retried_and_the_clock_never_goes_back(balance_envs, robot):
    env = balance_envs[robot]
    executor, ok, ctl = _execute(env, 0, controller=KnockAway, shift=(0.0, -0.1 * env.task_impl.scale, 0.0))
    assert ctl.knocked_at is not None and ok and ctl.info["is_success"]
    grasps = [s for s in executor.segments if s.description == "grasp the school bus toy"]
    assert grasps[0].attempts >= 2 and grasps[0].success  # closed on air, recovered, grasped it elsewhere
    times = np.array([f.sim_state[0] for f in ctl.frames])
    assert np.all(np.diff(times) > 0) and times[0] == 0.0
    _check_tiling([s.to_dict() for s in executor.segments], len(ctl.frames))


def test_without_retry_the_same_knock_fails_the_episode(balance_envs):
    env = balance_envs["panda"]
    executor, ok, ctl = _execute(env, 0, retry=False, controller=KnockAway, shift=(0.0, -0.1, 0.0))
    assert not ok and not ctl.info["is_success"]
    assert all(s.attempts == 1 for s in executor.segments)
    assert "not held" in executor.segments[2].reasons[0]  # the place found nothing in the hand


def test_producer_records_labels_that_tile_the_episode_and_replays_a_seed_exactly(balance_envs):
    env = balance_envs["panda"]
    producer = pickle.loads(pickle.dumps(ExploreProducer()))
    first = producer(env, seed=2)
    assert first.success and first.metadata["inferred_success"] and first.source == "explored"
    _check_tiling(first.metadata["subtasks"], len(first))
    assert first.metadata["tree"]["action"] == {
        "kind": "pick_place",
        "args": {"pick": "school bus toy", "place": "red block"},
    }
    assert all(f.task == "balance the bus on the block" for f in first.frames)
    again = producer(env, seed=2)
    assert np.array_equal([f.action for f in first.frames], [f.action for f in again.frames])
    assert first.metadata["subtasks"] == again.metadata["subtasks"]


def test_attempts_that_move_nothing_end_the_episode(balance_envs):
    """A bus out of reach: no grasp is found, nothing moves, and after three such attempts it stops."""
    env = balance_envs["panda"]
    observation, _ = env.reset(seed=0)
    joint = env.model.joint(BUS)
    env.data.qpos[joint.qposadr[0] : joint.qposadr[0] + 2] = (0.7, 0.85)  # on the table's far corner
    mujoco.mj_forward(env.model, env.data)
    config = ExploreConfig()
    ctx = SkillContext(
        env, Controller(env, observation, 100.0), Tools.for_env(env, config), ExploreRngs.for_seed(0), config
    )
    executor = Executor(ctx)
    assert not executor.run(plan_for("balance"))
    assert "3 attempts in a row moved nothing" in executor.stop_reason
    assert "no reachable grasp" in executor.stop_reason and ctx.ctl.frame_index == 0


def test_the_time_budget_stops_the_tree_mid_motion(balance_envs):
    env = balance_envs["panda"]
    observation, _ = env.reset(seed=0)
    config = ExploreConfig()
    ctl = Controller(env, observation, deadline=2.0)
    ctx = SkillContext(env, ctl, Tools.for_env(env, config), ExploreRngs.for_seed(0), config)
    executor = Executor(ctx)
    assert not executor.run(plan_for("balance"))
    assert executor.stop_reason == "time budget of 2 s spent"
    assert ctl.time == pytest.approx(2.0, abs=1.01 / env.options.fps)
    assert [s.end for s in executor.segments[:2]] == [ctl.frame_index] * 2


def test_tree_and_executor_reject_malformed_plans(balance_envs):
    check = Holds("check_on_top_of", "school bus toy", "red block")
    leaf = TaskNode("pick", check, action=Action("grasp", {"link": "school bus toy"}))
    with pytest.raises(ValueError, match="either children or an action"):
        TaskNode("both", check, children=[leaf], action=Action("grasp", {"link": "school bus toy"}))
    with pytest.raises(ValueError, match="either children or an action"):
        TaskNode("neither", check)
    env = balance_envs["panda"]
    observation, _ = env.reset(seed=0)
    config = ExploreConfig()
    ctx = SkillContext(
        env, Controller(env, observation, 100.0), Tools.for_env(env, config), ExploreRngs.for_seed(0), config
    )
    ghost = TaskNode("pick the ghost", check, action=Action("grasp", {"link": "ghost"}))
    with pytest.raises(ValueError, match="unknown object or part 'ghost'.*school bus toy"):
        Executor(ctx).run(ghost)


@pytest.mark.slow
@pytest.mark.timeout(1200)  # a worker process, its writer, and the merge
def test_explored_episodes_go_through_the_shared_runner(tmp_path):
    from lerobot_juicer.datagen.dataset.config import DatasetConfig, GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate_for_env
    from lerobot_juicer.envs.configs import JuicerTabletopEnvConfig

    env_cfg = JuicerTabletopEnvConfig(task="balance", robot="panda", obs_type="state")
    gen = GenerationConfig(
        dataset=DatasetConfig(repo_id="local/explored", root=tmp_path / "ds", num_episodes=1)
    )
    report = generate_for_env(gen, env_cfg, ExploreProducer(), generator="juicer-explore")
    assert report.episodes_written == 1 and report.successes == 1
    assert (tmp_path / "ds" / "meta" / "info.json").is_file()


@pytest.mark.parametrize("sampling", ["diverse", "canonical"])
def test_an_explored_episode_replayed_from_its_seed_and_stored_actions_retraces_it_exactly(
    balance_envs, sampling
):
    """What a policy is trained on is what the scene followed: the actions at the dataset's float32, stepped
    open-loop in a fresh env reset with the episode's seed, give every recorded observation bit for bit and
    solve the task again."""
    env = balance_envs["so100"]
    episode = ExploreProducer(config=explore_config(sampling))(env, 0)
    assert episode.success
    replay = JuicerEnv(task="balance", robot="so100", obs_type="state")
    observation, _ = replay.reset(seed=episode.seed)
    for index, frame in enumerate(episode.frames):
        for key, value in frame.observation.items():
            np.testing.assert_array_equal(observation[key], value, err_msg=f"frame {index}, {key}")
        observation, _, terminated, _, info = replay.step(np.asarray(frame.action, dtype=np.float32))
    assert terminated and info["is_success"]
