"""`one_leg` with `--env.screw=true`: the leg stood in the socket is caught by the thread, goes in only as
it is turned, and is assembled once seated and at rest; without the flag it drops straight in. A
square_table leg is caught by its own socket's thread; round_table's leg and base each by theirs."""

import numpy as np
import pytest

from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.tasks.legged_table import SOCKET_HEIGHT
from lerobot_juicer.testing.legged_table_states import simulate, stand_leg_over_socket, stand_over_mouth


def _assembled(env: JuicerEnv) -> int:
    return env.task_impl.evaluate(env).info["parts_assembled"]


def test_a_screwed_leg_goes_in_only_when_turned():
    env = JuicerEnv(task="one_leg", robot="so100", obs_type="state", task_options={"screw": True})
    env.reset(seed=0)
    stand_leg_over_socket(env)
    simulate(env, 0.5, push=0.5)  # pushed down hard, not turned
    [thread] = [t for t in env.task_impl.describe(env)["threads"] if t["engaged"]]
    assert _assembled(env) == 0
    assert "not in place" in env.task_impl.unmet(env)[0]
    simulate(env, 4.0, torque=-0.05)  # clockwise from above: in
    simulate(env, 1.0)  # released, settling
    [thread] = [t for t in env.task_impl.describe(env)["threads"] if t["engaged"]]
    assert thread["turns"] == pytest.approx((SOCKET_HEIGHT - 0.0005) / 0.0094, abs=0.02)
    assert _assembled(env) == 1
    env.close()


def test_a_leg_caught_within_the_position_band_counts_only_once_screwed_home():
    """FurnitureSim's 5 mm band alone would pass a leg turned a third of a turn short; its thread must be home."""
    env = JuicerEnv(task="one_leg", robot="so100", obs_type="state", task_options={"screw": True})
    env.reset(seed=0)
    stand_leg_over_socket(env, lift=-0.009, angle=5.5)  # caught 8.2 mm down, 3.3 mm above seated
    simulate(env, 1.0)
    [to_go] = [go for go in env.task_impl.threads.to_go(env.data) if go is not None]
    assert to_go / (2 * np.pi) == pytest.approx(
        (SOCKET_HEIGHT - 0.0005) / 0.0094 - 5.5 / (2 * np.pi), abs=0.02
    )
    assert _assembled(env) == 0
    assert env.task_impl.unmet(env) == [
        f"leg in place on tabletop but not screwed home: {to_go / (2 * np.pi):.2f} turns to go"
    ]
    env.close()


def test_screwing_adds_its_time_to_the_episode():
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    plain = JuicerAssemblyEnvConfig(task="one_leg")
    screwed = JuicerAssemblyEnvConfig(task="one_leg", screw=True)
    assert screwed.max_episode_steps - plain.max_episode_steps == 30 * 30
    assert JuicerAssemblyEnvConfig(task="one_leg", screw=True, episode_seconds=5.0).max_episode_steps == 150


def test_without_the_flag_the_leg_drops_straight_in():
    env = JuicerEnv(task="one_leg", robot="so100", obs_type="state")
    env.reset(seed=0)
    stand_leg_over_socket(env, angle=None)
    simulate(env, 1.5)
    assert "threads" not in env.task_impl.describe(env)
    assert _assembled(env) == 1
    env.close()


def test_a_task_without_threads_names_the_ones_with_them():
    with pytest.raises(ValueError, match="peg_in_hole.* has no screw threads.*tasks with threads: one_leg"):
        JuicerEnv(task="peg_in_hole", obs_type="state", task_options={"screw": True})


def test_each_square_table_leg_is_caught_by_its_own_socket_and_screws_home():
    env = JuicerEnv(task="square_table", robot="so100", obs_type="state", task_options={"screw": True})
    env.reset(seed=0)
    threads = env.task_impl.threads
    assert len(threads.threads) == 8  # a thread per leg end and socket
    stand_leg_over_socket(env, leg="leg_3")
    simulate(env, 0.3, leg="leg_3")
    [caught] = [t.name for t, on in zip(threads.threads, threads.engaged(env.data), strict=True) if on]
    assert caught.startswith("socket_leg_3_")
    simulate(env, 4.0, torque=-0.05, leg="leg_3")
    simulate(env, 1.0, leg="leg_3")
    assert _assembled(env) == 1
    assert env.task_impl.unmet(env)[0].startswith("leg_1 not in place")
    env.close()


def test_the_round_table_leg_screws_into_the_hub_and_the_base_into_the_leg():
    # Panda: its home pose holds the hand 30 cm up, clear of a base over the standing leg.
    env = JuicerEnv(task="round_table", robot="panda", obs_type="state", task_options={"screw": True})
    env.reset(seed=0)
    hub, socket = env.task_impl.threads.threads
    assert (hub.male, hub.female, socket.male, socket.female) == ("leg", "tabletop", "base", "leg")
    for thread, done in ((hub, 1), (socket, 2)):
        stand_over_mouth(env, thread)
        simulate(env, 0.3, leg=thread.male)
        threads = env.task_impl.threads
        engaged = {t.name: on for t, on in zip(threads.threads, threads.engaged(env.data), strict=True)}
        assert engaged[thread.name], thread.name
        assert _assembled(env) == done - 1  # caught, not yet turned home
        simulate(env, 4.0, torque=-0.05, leg=thread.male)
        simulate(env, 1.0, leg=thread.male)
        assert _assembled(env) == done, env.task_impl.unmet(env)
    env.close()
