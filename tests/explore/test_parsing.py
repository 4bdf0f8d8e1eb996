"""The reply parsers: well-formed ScalingUp-style replies parse, malformed ones fail with their reason."""

import pytest

from lerobot_juicer.explore.errors import LLMReplyError
from lerobot_juicer.explore.parsing import (
    answer_text,
    parse_object_part,
    parse_one_or_multiple,
    parse_rewrite,
    parse_subtasks,
    split_state_phrase,
)

MAILBOX = ["mailbox", "mailbox lid", "mailbox lid handle", "mailbox flag", "amazon package", "table"]
PLAN = (
    " the package has to go in, so the lid opens first and closes last.\n"
    "answer:\n"
    "1. open the mailbox lid\n"
    "2. with the mailbox lid opened, move the amazon package from the table into the mailbox.\n"
    "3) with the amazon package in the mailbox, raise the mailbox flag\n"
    "4.   with the amazon package in the mailbox and the mailbox flag raised,   close the mailbox lid\n"
    "These steps leave the mailbox as it was.\n"
    "#\n"
    "task: stack the blocks\n"
    "answer:\n"
    "1. pick up the red block\n"
)


def test_a_plan_parses_into_its_numbered_subtasks_up_to_the_next_example():
    assert parse_subtasks(PLAN) == [
        "open the mailbox lid",
        "with the mailbox lid opened, move the amazon package from the table into the mailbox",
        "with the amazon package in the mailbox, raise the mailbox flag",
        "with the amazon package in the mailbox and the mailbox flag raised, close the mailbox lid",
    ]


@pytest.mark.parametrize(
    ("reply", "reason"),
    [
        ("the lid must open first\n1. open the mailbox lid", "no 'answer:' in the reply"),
        ("reasoning\nanswer:\n#\ntask: x", "the answer is empty"),
        ("answer: open the lid, then close it", "lists no numbered subtasks"),
        ("answer:\n1. open the lid\n3. close the lid", "subtask 3 follows subtask 1"),
        ("answer:\n2. open the lid", "subtask 2 follows subtask 0"),
        ("answer:\n1. open the lid\n2. .", "subtask 2 is empty"),
        ("answer:\n" + "".join(f"{i}. step {i}\n" for i in range(1, 23)), "more than 20 subtasks"),
        ("answer: " + "x" * 1200, "longer than 1000 characters"),
    ],
)
def test_malformed_plans_fail_with_their_reason(reply, reason):
    with pytest.raises(LLMReplyError, match=reason):
        parse_subtasks(reply)


@pytest.mark.parametrize(
    ("reply", "kind"),
    [
        (" the lid and the package are touched.\nanswer: multiple", "multiple"),
        ("only the drawer.\nanswer: one\n#\ntask: stack", "one"),
        ("answer: 'multiple objects'.", "multiple"),
        ("answer: One object", "one"),
        ("answer: **one**", "one"),
    ],
)
def test_one_or_multiple(reply, kind):
    assert parse_one_or_multiple(reply) == kind


@pytest.mark.parametrize(
    "reply",
    ["answer: both", "answer: one or multiple", "answer: multiple, because", "answer: none", "multiple"],
)
def test_one_or_multiple_refuses_anything_else(reply):
    with pytest.raises(LLMReplyError):
        parse_one_or_multiple(reply)


def test_rewrite_takes_the_first_paragraph_as_one_line():
    reply = (
        " the mailbox has a lid.\nanswer: open the mailbox lid, place the amazon package inside the mailbox,\n"
        "  raise the mailbox flag, and then close the mailbox lid\n\nI hope this helps.\n#\ntask: x"
    )
    assert parse_rewrite(reply) == (
        "open the mailbox lid, place the amazon package inside the mailbox, raise the mailbox flag, "
        "and then close the mailbox lid"
    )
    with pytest.raises(LLMReplyError, match="the rewritten task is empty"):
        parse_rewrite('answer: ""')
    with pytest.raises(LLMReplyError, match="no 'answer:'"):
        parse_rewrite("open the lid")


@pytest.mark.parametrize(
    ("reply", "part"),
    [
        (" mailbox lid handle", "mailbox lid handle"),
        (' "Mailbox_Lid_Handle".\n#\ntask: x', "mailbox lid handle"),
        ("reasoning: the flag is raised.\nanswer: mailbox flag", "mailbox flag"),
        ("answer: `amazon package`", "amazon package"),
    ],
)
def test_object_part_names_one_part_of_the_scene(reply, part):
    assert parse_object_part(reply, MAILBOX) == part


@pytest.mark.parametrize(
    "reply", [" lid", " the mailbox lid handle", " handle of the lid", "", " mailbox, table"]
)
def test_object_part_refuses_names_outside_the_scene(reply):
    with pytest.raises(LLMReplyError):
        parse_object_part(reply, MAILBOX)


def test_answer_text_and_state_phrases():
    assert answer_text("reasoning: x\nAnswer:  yes \ntask: next") == "yes"
    assert answer_text(" lid", required=False) == "lid"
    assert split_state_phrase("with the mailbox lid opened, move the package into the mailbox") == (
        "with the mailbox lid opened",
        "move the package into the mailbox",
    )
    assert split_state_phrase("  open the mailbox lid ") == (None, "open the mailbox lid")
