"""The shared runner's progress bar: success rate, retries per kept episode where the producer reports
them (juicer-explore's verify & retry), frames per second."""

from lerobot_juicer.datagen.dataset.generate import _Progress


def _episode(attempts: int, success: bool, **extra) -> dict:
    return {"attempts": attempts, "success": success, "frames": 10, "reasons": [], **extra}


def test_the_bar_shows_retries_per_kept_episode_when_the_producer_reports_them():
    progress = _Progress("juicer-explore", 3, {}, 0)
    progress.consume("episode", _episode(2, True, retries=3))
    progress.consume("episode", _episode(1, True, retries=0))
    progress.consume("failed", {"attempts": 2, "reasons": ["planning failed: x", "not successful"]})
    fields = progress.postfix()
    assert list(fields) == ["success", "retries", "fps"]
    assert fields["success"] == "40%" and fields["retries"] == "1.5/ep"  # 2 of 5 attempts; (3 + 0) / 2
    assert "retries=1.5/ep" in progress.bar.postfix
    progress.close()


def test_producers_without_retries_get_no_retries_field():
    progress = _Progress("juicer-demos", 1, {}, 0)
    progress.consume("episode", _episode(1, True))
    assert list(progress.postfix()) == ["success", "fps"] and "retries" not in progress.bar.postfix
    progress.close()
