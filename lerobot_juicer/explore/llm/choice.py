"""Multiple-choice steps: what is scored, how a constrained answer is asked, and what counts as one.

Scoring: each option is the continuation `" " + option + "\\n"` of the prompt (no leading space when
the prompt ends in whitespace), or in chat form the assistant's whole reply `option` followed by the
end-of-turn token; the option with the highest summed log-probability wins (ties: the first listed).
The end marker keeps a prefix of a longer option ("yellow" for "yellow block") from winning for being
short. Constrained answers: the reply must be exactly one option, bare, as a JSON string, or as the
JSON object `{"answer": option}`, optionally inside one markdown code fence; anything else is
malformed. No case folding, no substring search, no edit distance.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence

from lerobot_juicer.explore.errors import LLMReplyError

# Two worked turns of our own that show a chat model the reply format before the real question.
PRIMER = (
    ("Which of these is a fruit?", ("hammer", "apple", "table"), "apple"),
    ("Which of these can hold water?", ("cup", "pencil"), "cup"),
)
CHOICE_MAX_TOKENS = 64
_FENCE = re.compile(r"^```[a-zA-Z]*\n?(.*?)\n?```$", flags=re.S)


def check_options(options: Sequence[str]) -> list[str]:
    """The options as a list; a ValueError unless they are distinct, non-empty, one-line strings."""
    if isinstance(options, str) or not options:
        raise ValueError(f"options must be a non-empty list of strings, got {options!r}")
    options = list(options)
    for option in options:
        if not isinstance(option, str) or not option.strip() or "\n" in option or option != option.strip():
            raise ValueError(
                f"each option must be a non-empty one-line string without outer spaces: {option!r}"
            )
    if len(set(options)) != len(options):
        raise ValueError(f"options must be distinct: {options}")
    return options


def scored_continuation(prompt: str, option: str) -> str:
    """The text whose log-probability after `prompt` scores `option` (completion form)."""
    return ("" if not prompt or prompt[-1].isspace() else " ") + option + "\n"


def best_option(scores: Sequence[float], options: Sequence[str]) -> str:
    if len(scores) != len(options) or not all(
        isinstance(s, int | float) and not math.isnan(s) for s in scores
    ):
        raise LLMReplyError(f"scores {list(scores)} do not score the {len(options)} options")
    return options[max(range(len(options)), key=lambda i: (scores[i], -i))]


def instruction(options: Sequence[str]) -> str:
    return f"Reply with exactly one of: {', '.join(options)}."


def choice_messages(prompt: str, options: Sequence[str]) -> list[dict[str, str]]:
    """Chat messages asking for one option: the primer turns, then `prompt` with the instruction."""
    messages = []
    for question, shown, answer in PRIMER:
        messages.append({"role": "user", "content": f"{question}\n\n{instruction(shown)}"})
        messages.append({"role": "assistant", "content": answer})
    messages.append({"role": "user", "content": f"{prompt}\n\n{instruction(options)}"})
    return messages


def choice_schema(options: Sequence[str]) -> dict:
    """JSON schema of `{"answer": <one option>}`."""
    return {
        "type": "object",
        "properties": {"answer": {"type": "string", "enum": list(options)}},
        "required": ["answer"],
        "additionalProperties": False,
    }


def parse_choice(reply: str, options: Sequence[str]) -> str:
    """The option `reply` names exactly (see the module docstring), else `LLMReplyError`."""
    text = (reply or "").strip()
    fenced = _FENCE.match(text)
    if fenced:
        text = fenced.group(1).strip()
    if text in options:
        return text
    try:
        value = json.loads(text)
    except ValueError:
        value = None
    if isinstance(value, dict) and set(value) == {"answer"}:
        value = value["answer"]
    if isinstance(value, str) and value in options:
        return value
    shown = reply if len(reply or "") <= 80 else reply[:77] + "..."
    raise LLMReplyError(f"reply {shown!r} is not exactly one of: {', '.join(options)}")
