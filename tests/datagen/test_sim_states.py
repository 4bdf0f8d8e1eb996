"""Which rows of a juicer_sim state log a `lerobot-record` dataset's episodes saved."""

import numpy as np
import pytest

from lerobot_juicer.datagen.dataset.sim_states import StateLog, episode_offsets


def _log_rows(n: int, seed: int) -> np.ndarray:
    return np.cumsum(np.random.default_rng(seed).normal(size=(n, 6)), axis=0)


def test_episodes_are_found_after_each_other_past_unsaved_rows():
    log = _log_rows(100, 0)
    episodes = [log[5:30].astype(np.float32), log[42:90].astype(np.float32)]  # float32, as recorded
    assert episode_offsets(log, episodes) == [5, 42]


def test_an_episode_missing_from_the_log_or_out_of_order_is_refused():
    log = _log_rows(100, 0)
    with pytest.raises(ValueError, match="episode 0 .* not in the state log"):
        episode_offsets(log, [_log_rows(10, 1)])
    with pytest.raises(ValueError, match="episode 1 .* not in the state log after row 60"):
        episode_offsets(log, [log[40:60], log[10:20]])


def test_an_episode_whose_arm_never_moved_is_ambiguous():
    log = np.concatenate([_log_rows(10, 0), np.zeros((20, 6))])
    with pytest.raises(ValueError, match="did not move"):
        episode_offsets(log, [np.zeros((5, 6))])


def test_a_file_that_is_not_a_state_log_is_named(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, something=np.zeros(3))
    with pytest.raises(ValueError, match="not a juicer_sim state log"):
        StateLog.load(path)
