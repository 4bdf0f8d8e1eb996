"""The lamp: a bulb that rolls, screws into the base's cap, and a shade that counts only over it."""

import mujoco
import numpy as np
import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.naming import PART_PREFIX
from lerobot_juicer.envs.tasks.assembly import Assembly, in_place, relative_pose
from lerobot_juicer.envs.tasks.lamp import CAP_TOP, RIM_INNER, SHADE_HEIGHT, TOP_INNER, Lamp
from lerobot_juicer.testing.assembly_states import put_at_assembled_pose
from lerobot_juicer.testing.legged_table_states import simulate, stand_over_mouth


def test_the_lying_bulb_rests_tilted_and_rolls_when_nudged():
    env = JuicerEnv(task="lamp", robot="so100", obs_type="state")
    env.reset(seed=0)
    simulate(env, 1.0, leg="bulb")
    start, quat = env.part_poses()["bulb"]
    axis = np.zeros(9)
    mujoco.mju_quat2Mat(axis, quat)
    tilt = np.rad2deg(np.arcsin(abs(axis[8])))  # the axis' rise: glass wider than the collar
    assert 1.0 < tilt < 8.0, tilt
    joint = env.model.joint(PART_PREFIX + "bulb")
    env.data.qvel[joint.dofadr[0] : joint.dofadr[0] + 3] = [0.05, 0.0, 0.0]  # a 5 cm/s nudge
    simulate(env, 1.5, leg="bulb")
    rolled = env.part_poses()["bulb"][0]
    assert np.linalg.norm(rolled[:2] - start[:2]) > 0.02  # a box would stop within millimetres
    assert abs(rolled[2] - start[2]) < 0.001  # on its side still
    env.close()


def test_the_bulb_screws_home_and_the_shade_counts_only_over_it():
    # Panda: its home pose holds the hand clear of the cap (an SO-100's jaws are over it).
    env = JuicerEnv(task="lamp", robot="panda", obs_type="state", task_options={"screw": True})
    env.reset(seed=0)
    bulb, shade = env.task_impl.assemblies
    put_at_assembled_pose(env, shade, offset=(0, 0, 0.003))
    simulate(env, 1.0, leg="shade")
    assert in_place(env.model, env.data, shade)
    assert env.info()["parts_assembled"] == 0  # resting on the cap, but no bulb under it
    assert (
        env.task_impl.unmet(env)[1] == "shade in place on base but bulb is not assembled yet (it goes first)"
    )
    put_at_assembled_pose(env, shade, offset=(0.2, 0, 0.003))  # out of the way
    simulate(env, 0.5, leg="shade")

    stand_over_mouth(env, env.task_impl.threads.threads[0])
    simulate(env, 0.3, leg="bulb")
    assert env.task_impl.threads.engaged(env.data) == [True]
    assert env.info()["parts_assembled"] == 0  # caught, not yet turned home
    simulate(env, 4.0, torque=-0.05, leg="bulb")
    simulate(env, 1.0, leg="bulb")
    assert env.info()["parts_assembled"] == 1, env.task_impl.unmet(env)

    put_at_assembled_pose(env, shade, offset=(0, 0, 0.003))
    simulate(env, 1.0, leg="shade")
    rest = relative_pose(env.model, env.data, "shade", "base")[0]
    assert abs(rest[2] - shade.rel_pos[2]) < 0.001  # set down over the bulb, it rests on the cap's rim
    assert env.info()["is_success"], env.task_impl.unmet(env)
    env.close()


def test_the_shade_narrows_from_its_rim_to_its_top():
    """Rays from the standing shade's axis meet its inner faces, the flats of a 12-gon round a circle
    that shrinks from RIM_INNER at the rim to TOP_INNER at the top."""
    env = JuicerEnv(task="lamp", robot="panda", obs_type="state")
    env.reset(seed=0)
    pos, _ = env.part_poses()["shade"]
    shade = env.model.body(PART_PREFIX + "shade").id
    hit = np.zeros(1, np.int32)
    for height in (0.003, SHADE_HEIGHT / 2, SHADE_HEIGHT - 0.003):
        inner = RIM_INNER - (RIM_INNER - TOP_INNER) * height / SHADE_HEIGHT
        for angle in np.linspace(0, 2 * np.pi, 7)[:-1]:
            direction = np.array([np.cos(angle), np.sin(angle), 0.0])
            d = mujoco.mj_ray(env.model, env.data, pos + [0, 0, height], direction, None, 1, -1, hit)
            assert env.model.geom_bodyid[hit[0]] == shade
            assert inner - 1e-4 < d < inner / np.cos(np.pi / 12) + 1e-4, (height, angle, d)
    # Set down over the base it rests with its rim below the cap's top and its spider above the glass.
    assert Lamp.assemblies[1].rel_pos[2] < CAP_TOP < Lamp.assemblies[1].rel_pos[2] + SHADE_HEIGHT
    env.close()


def test_an_assembly_after_one_that_is_not_earlier_is_refused():
    class Backwards(Lamp):
        assemblies = [Assembly("shade", "base", (0, 0, 0), after="bulb"), Lamp.assemblies[0]]

    with pytest.raises(ValueError, match="shade is assembled after 'bulb', which is not an earlier child"):
        Backwards()
