"""The `juicer-*` commands end a bad flag value with the config's own message."""

import pytest

from lerobot_juicer.cli import parse_flags
from lerobot_juicer.datagen.demos import DemosConfig


@pytest.mark.parametrize(
    ("flag", "expected"),
    [
        ("--env.task=round_table", "unknown task 'round_table'; choose one of: one_leg, peg_in_hole"),
        ("--rgb_encoder.vcodec=xvid", "Invalid vcodec 'xvid'. Must be one of: ['auto', 'h264'"),
    ],
)
def test_a_bad_value_exits_with_the_valid_choices_not_a_traceback(flag, expected):
    with pytest.raises(SystemExit) as exit_info:
        parse_flags(DemosConfig, args=[flag])
    assert expected in str(exit_info.value.code)


def test_good_flags_parse_as_draccus_does():
    cfg = parse_flags(
        DemosConfig, args=["--env.task=one_leg", "--num_episodes=3", "--rgb_encoder.vcodec=h264"]
    )
    assert (cfg.env.task, cfg.num_episodes, cfg.rgb_encoder.vcodec) == ("one_leg", 3, "h264")
