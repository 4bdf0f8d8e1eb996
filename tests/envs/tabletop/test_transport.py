import hashlib

import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.robot_catalog import ROBOTS
from lerobot_juicer.envs.state_api import check_inside, check_on_top_of
from lerobot_juicer.envs.tasks.tabletop import domains
from lerobot_juicer.envs.tasks.tabletop.toys import (
    MAX_SMALLEST_EXTENT,
    TEST_TOYS,
    TRAIN_TOYS,
    add_toy_geoms,
    capped_extents,
    toys,
)


def make(robot="so100", split="train", **kw):
    return JuicerEnv(task="transport", robot=robot, obs_type="state", task_options={"toy_split": split}, **kw)


def toy_geoms(env) -> np.ndarray:
    body = env.model.body("part/toy").id
    return np.flatnonzero(env.model.geom_bodyid == body)


def pieces_digest(split: str) -> str:
    text = repr(
        [
            (t.name, [(p.kind, np.round(p.size, 9).tolist(), np.round(p.pos, 9).tolist()) for p in t.pieces])
            for t in toys(split)
        ]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def test_the_domain_string_time_limit_and_splits():
    assert domains()["transport"] == ["transport"]
    env = make()
    assert env.task_description == "move the toy into the left bin"
    assert env.task_impl.episode_seconds == 100.0
    assert (len(TRAIN_TOYS), len(TEST_TOYS)) == (22, 8)
    assert len(toys("train")) == 22 and len(toys("test")) == 8
    assert len(toy_geoms(make(split="test"))) == sum(len(t.pieces) for t in toys("test"))


def compiled_box(toy, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The toy alone on a body at the origin: (lo, hi) of its geoms' boxes, as MuJoCo bounds them."""
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body()
    body.add_freejoint()
    add_toy_geoms(body, toy, scale)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    corners = []
    for g in range(m.ngeom):
        c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        for sign in np.array(np.meshgrid(*[[-1, 1]] * 3)).T.reshape(-1, 3):
            corners.append(d.geom_xpos[g] + d.geom_xmat[g].reshape(3, 3) @ (c + sign * h))
    return np.min(corners, axis=0), np.max(corners, axis=0)


def test_toys_are_deterministic_primitive_unions_fitted_to_their_extents():
    for split, table in (("train", TRAIN_TOYS), ("test", TEST_TOYS)):
        for toy in toys(split):
            assert 2 <= len(toy.pieces) <= 6 and {p.kind for p in toy.pieces} <= {
                "box",
                "capsule",
                "ellipsoid",
            }
            lo, hi = compiled_box(toy)
            np.testing.assert_allclose(hi - lo, capped_extents(table[toy.name]), atol=1e-9, err_msg=toy.name)
            np.testing.assert_allclose(hi + lo, 0.0, atol=1e-9)  # centred on the body origin
            assert min(toy.extents) <= MAX_SMALLEST_EXTENT
    # The same toys on every machine: the generator is seeded by the names alone.
    assert (pieces_digest("train"), pieces_digest("test")) == ("b18e7fb6bde3724c", "8eeb9551e41ab891")


def test_train_and_test_toys_share_no_name_and_no_shape():
    train, test = toys("train"), toys("test")
    assert not {t.name for t in train} & {t.name for t in test}
    shapes = [tuple(sorted((p.kind, p.size) for p in t.pieces)) for t in train + test]
    assert len(set(shapes)) == len(shapes)
    extents = [tuple(t.extents) for t in train + test]
    assert len(set(extents)) == len(extents)


def test_an_unknown_split_or_option_lists_the_choices():
    with pytest.raises(ValueError, match="unknown toy_split 'val'; choose one of: train, test"):
        make(split="val")
    with pytest.raises(ValueError, match="takes options toy_split"):
        JuicerEnv(task="transport", robot="so100", obs_type="state", task_options={"colour": "red"})


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_every_robot_resets_onto_the_right_bin_and_holds_still(robot):
    env = make(robot)
    for seed in range(2):
        env.reset(seed=seed)
        state = env.state()
        assert check_on_top_of(state, "toy", "right bin", threshold=0.5) or check_inside(
            state, "toy", "right bin"
        )
        assert not env.info()["is_success"]
        start = env.data.body("part/toy").xpos.copy()
        for _ in range(env.options.fps):
            _, _, terminated, _, _ = env.step(env.joint_positions())
        assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
        assert not terminated
        assert np.linalg.norm(env.data.body("part/toy").xpos - start) < 0.002, env.task_impl.toy_name


def test_only_the_chosen_toy_collides_renders_and_has_a_box():
    env = make(split="test")
    m = env.model
    seen = set()
    for seed in range(6):
        env.reset(seed=seed)
        task = env.task_impl
        seen.add(task.toy)
        on = np.array(
            [m.geom(int(g)).name.startswith(f"toy/{task.bank.toys[task.toy].key}/") for g in toy_geoms(env)]
        )
        geoms = toy_geoms(env)
        assert (m.geom_contype[geoms][on] > 0).all() and (m.geom_contype[geoms][~on] == 0).all()
        assert (m.geom_conaffinity[geoms][~on] == 0).all() and (m.geom_rgba[geoms][~on, 3] == 0).all()
        lo, hi = env.state().link("toy").local_aabb
        np.testing.assert_allclose(
            hi - lo, task.scale * np.asarray(task.bank.toys[task.toy].extents), atol=1e-9
        )
        single = mujoco.MjSpec()
        body = single.worldbody.add_body()
        body.add_freejoint()
        add_toy_geoms(body, task.bank.toys[task.toy], task.scale)
        alone = single.compile()
        toy_body = m.body("part/toy").id
        assert m.body_mass[toy_body] == alone.body_mass[1]
        np.testing.assert_array_equal(m.body_inertia[toy_body], alone.body_inertia[1])
    assert len(seen) > 1


def test_layout_redraws_keep_the_episode_toy():
    env = make()
    env.reset(seed=0)
    task = env.task_impl
    toy = task.toy
    pose = env.data.body("part/toy").xpos.copy()
    for seed in range(5):
        task.initial_poses(env.robot, np.random.default_rng(seed), env.randomness)
        assert task.toy == toy
    env.reset(seed=0)  # the episode's toy and drop come from the seeded env
    assert task.toy == toy and np.array_equal(env.data.body("part/toy").xpos, pose)


def test_success_with_the_toy_dropped_into_the_left_bin():
    env = make("koch")
    env.reset(seed=1)
    s = env.task_impl.scale
    adr = env.model.joint("part/toy").qposadr[0]
    env.data.qpos[adr : adr + 3] = env.data.body("part/left_bin").xpos + [0, 0, 0.3 * s]
    mujoco.mj_forward(env.model, env.data)
    assert not env.info()["is_success"]
    for _ in range(env.options.fps):
        _, _, terminated, _, info = env.step(env.joint_positions())
    assert info["is_success"] and terminated


def test_replay_after_set_state_reproduces_the_toy_and_the_motion():
    env = make()
    env.reset(seed=2)
    adr = env.model.joint("part/toy").qposadr[0]
    env.data.qpos[adr + 2] += 0.05 * env.task_impl.scale  # lifted: it falls during the run
    mujoco.mj_forward(env.model, env.data)
    action = env.joint_positions()
    for _ in range(30):
        env.step(action)
    saved, toy = env.get_state(), env.task_impl.toy

    def run():
        out = []
        for _ in range(30):
            env.step(action)
            out.append(env.data.qpos.copy())
        return np.array(out)

    first = run()
    seed = next(s for s in range(3, 50) if (env.reset(seed=s), env.task_impl.toy != toy)[1])
    assert env.task_impl.toy != toy, seed
    env.set_state(saved)
    assert env.task_impl.toy == toy
    assert np.array_equal(run(), first)


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_every_toy_fits_the_jaw_and_the_bins_are_reachable(robot, jaw_opening):
    env = make(robot)
    s, opening = env.task_impl.scale, jaw_opening(env)
    assert s * MAX_SMALLEST_EXTENT < opening
    for toy in toys("train") + toys("test"):
        assert s * min(toy.extents) < opening, toy.name
    for seed in range(3):
        env.reset(seed=seed)
        home = env.data.qpos[env._qadr].copy()
        toy = env.data.body("part/toy").xpos.copy()
        left = env.data.body("part/left_bin").xpos + [0, 0, 0.15 * s]
        # Solved in order, each from the last answer, as a pick and place would move.
        q = home
        for name, p in {
            "toy pre-grasp": toy + [0, 0, 0.1 * s],
            "toy": toy,
            "over the left bin": left,
        }.items():
            radial = p[:2] / np.linalg.norm(p[:2])
            down = np.column_stack(
                [[-radial[1], radial[0], 0.0], [radial[0], radial[1], 0.0], [0.0, 0.0, -1.0]]
            )
            q = np.append(env.ik.solve(q, p, down), 0.0)
            position, _ = env.ik.forward(q)
            assert np.linalg.norm(position - p) < 0.005, (name, seed, np.linalg.norm(position - p))
