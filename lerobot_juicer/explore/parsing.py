"""Defensive parsers for the explorer's text replies, in ScalingUp's format (`reasoning: ... answer: ...`).

Each parser returns a typed value or raises `LLMReplyError` saying what was wrong, which `LLMBackend.ask`
counts and asks again. The answer is the text after the first `answer:` (or the whole reply when the
prompt itself ended in `answer:`), up to the next few-shot example a model may run on into (a line
starting with `#`, `task:` or `scene:`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Literal

from lerobot_juicer.envs.state_api import _key
from lerobot_juicer.explore.errors import LLMReplyError

MAX_SUBTASKS = 20
MAX_ANSWER_CHARS = 1000
_ANSWER = re.compile(r"(?:^|\s)answer\s*:", flags=re.I)
_NEXT_SHOT = re.compile(r"^\s*(?:#|task\s*:|scene\s*:)", flags=re.I)
_ITEM = re.compile(r"^\s*(\d+)\s*[.)]\s+(.*\S)\s*$")
_ONE_OR_MULTIPLE = re.compile(r"^[\"'`*\s]*(one|multiple)(?:\s+objects?)?[\"'`*.!\s]*$", flags=re.I)
_STATE_PHRASE = re.compile(r"^\s*(with\s[^,]+),\s*(.+)$", flags=re.I | re.S)


def _shown(text: str) -> str:
    return repr(text if len(text) <= 80 else text[:77] + "...")


def answer_text(reply: str, *, required: bool = True) -> str:
    """The reply's answer (see the module docstring); `required=False` takes the whole reply when it
    has no `answer:` marker."""
    match = _ANSWER.search(reply or "")
    if match is None and required:
        raise LLMReplyError(f"no 'answer:' in the reply {_shown(reply or '')}")
    text = reply[match.end() :] if match else reply or ""
    lines = []
    for line in text.split("\n"):
        if _NEXT_SHOT.match(line):
            break
        lines.append(line)
    answer = "\n".join(lines).strip()
    if not answer:
        raise LLMReplyError("the answer is empty")
    if len(answer) > MAX_ANSWER_CHARS:
        raise LLMReplyError(f"the answer is longer than {MAX_ANSWER_CHARS} characters")
    return answer


def parse_rewrite(reply: str) -> str:
    """The ambiguity handler's task description: the answer's first paragraph as one line."""
    paragraph = answer_text(reply).split("\n\n")[0]
    text = " ".join(paragraph.split()).strip("\"'` ")
    if not text:
        raise LLMReplyError("the rewritten task is empty")
    return text


def parse_one_or_multiple(reply: str) -> Literal["one", "multiple"]:
    """Whether the task touches "one" object or "multiple"; any other answer is malformed."""
    answer = answer_text(reply)
    match = _ONE_OR_MULTIPLE.match(answer)
    if match is None:
        raise LLMReplyError(f"the answer {_shown(answer)} is neither 'one' nor 'multiple'")
    return "one" if match.group(1).casefold() == "one" else "multiple"


def parse_subtasks(reply: str) -> list[str]:
    """The planner's numbered subtasks `1. ...`, `2. ...` after `answer:`, in order.

    Lines before the first item are skipped and the list ends at the first line after it that is not
    an item; the numbers must run 1, 2, 3, ... and each item must say something.
    """
    items: list[str] = []
    for line in answer_text(reply).split("\n"):
        match = _ITEM.match(line)
        if match is None:
            if items and line.strip():
                break
            continue
        number, text = int(match.group(1)), match.group(2).strip().rstrip(".").strip()
        if number != len(items) + 1:
            raise LLMReplyError(
                f"subtask {number} follows subtask {len(items)}: the numbering must be 1, 2, 3, ..."
            )
        if not text:
            raise LLMReplyError(f"subtask {number} is empty")
        items.append(" ".join(text.split()))
        if len(items) > MAX_SUBTASKS:
            raise LLMReplyError(f"more than {MAX_SUBTASKS} subtasks")
    if not items:
        raise LLMReplyError("the answer lists no numbered subtasks ('1. ...')")
    return items


def parse_object_part(reply: str, names: Iterable[str]) -> str:
    """The one scene name the answer gives, spelled as in `names` (case, `_` and spacing aside)."""
    names = list(names)
    answer = answer_text(reply, required=False).split("\n")[0]
    text = answer.strip().strip("\"'`*").strip().rstrip(".").strip("\"'`*").strip()
    by_key = {_key(name): name for name in names}
    if _key(text) not in by_key:
        raise LLMReplyError(f"the answer {_shown(text)} is not a part in the scene ({', '.join(names)})")
    return by_key[_key(text)]


def split_state_phrase(task: str) -> tuple[str | None, str]:
    """("with the mailbox lid opened", "move ...") for a task starting with a state phrase, else (None, task)."""
    match = _STATE_PHRASE.match(task)
    if match is None:
        return None, task.strip()
    return " ".join(match.group(1).split()), match.group(2).strip()
