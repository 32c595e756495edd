"""Reading every decision of the reasoner while the server answers
(``OpenAIConfig.readable_decisions``).

A small model often ends its reasoning without the line the prompt asked for ("Answer: B",
"Stop: yes"), or cuts it off at ``max_tokens``. Instead of an empty prediction (or "continue"),
the decision is then read in this order, each path counted per role (``fallbacks``):

- multiple choice: a short follow-up with the reasoning as context, constrained by a JSON schema
  whose answer is one of the option letters (``answer_follow_up``); else the option letter with
  the highest log-probability in that follow-up's reply (``answer_logprobs``); else the option
  the reasoning names last (``answer_mentioned``); else the first option (``answer_first_choice``);
- the stop check: the same follow-up with yes / no (``stop_follow_up``), its log-probabilities
  (``stop_logprobs``), else "continue" (``unread_stop`` alone, as before);
- open questions: a follow-up asking for the short answer only (``answer_follow_up``), else the
  reasoning's last line (``answer_last_line``).

The first read failing is counted as before (``unread_answer``, ``unread_stop``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from fasteqa.perception.lexical.lexicon import yes_no
from fasteqa.perception.shared import prompts
from fasteqa.types import CHOICE_LETTERS, EpisodeTask

STOP_SCHEMA = {
    "type": "object",
    "properties": {"stop": {"type": "string", "enum": ["yes", "no"]}},
    "required": ["stop"],
    "additionalProperties": False,
}


def choice_schema(letters: Sequence[str]) -> dict:
    """The follow-up's schema: {"answer": one of ``letters``}."""
    return {
        "type": "object",
        "properties": {"answer": {"type": "string", "enum": list(letters)}},
        "required": ["answer"],
        "additionalProperties": False,
    }


def letters_of(question: EpisodeTask) -> tuple[str, ...]:
    return tuple(CHOICE_LETTERS[: len(question.choices or ())])


def letter_from_logprobs(top_logprobs, letters: Sequence[str]) -> str | None:
    """At the first generated token that is an option letter, the letter with the highest
    log-probability among its alternatives; None when no token is one."""
    for alternatives in top_logprobs or ():
        scored = [(_letter(t, letters), lp) for t, lp in alternatives]
        best = max(alternatives, key=lambda a: a[1]) if alternatives else ("", 0.0)
        if _letter(best[0], letters) is None:
            continue
        return max(((x, lp) for x, lp in scored if x is not None), key=lambda a: a[1])[0]
    return None


def _letter(token: str, letters: Sequence[str]) -> str | None:
    core = re.sub(r"[^A-Za-z]", "", token)
    return core if len(core) == 1 and core in letters else None


def yes_from_logprobs(top_logprobs) -> float | None:
    """p("yes") at the first generated token that is a yes or a no (a JSON reply's value), from
    its alternatives; None when no token is one."""
    found = yes_positions(top_logprobs)
    return found[0] if found else None


def _yes_no_word(token: str) -> bool | None:
    word = re.sub(r"[^a-z]", "", token.lower())
    return True if word in ("yes", "true") else False if word in ("no", "false") else None


def yes_positions(top_logprobs) -> list[float]:
    """p("yes") at every generated token that is a yes or a no, in order (a JSON reply with
    several yes / no values)."""
    out = []
    for alternatives in top_logprobs or ():
        best = max(alternatives, key=lambda a: a[1]) if alternatives else ("", 0.0)
        if _yes_no_word(best[0]) is None:
            continue
        p_yes = sum(math.exp(lp) for t, lp in alternatives if _yes_no_word(t) is True)
        p_no = sum(math.exp(lp) for t, lp in alternatives if _yes_no_word(t) is False)
        out.append(p_yes / (p_yes + p_no))
    return out


def choice_in_reply(text: str, question: EpisodeTask) -> str | None:
    """The option letter of a follow-up reply: its JSON ``answer``, else the reply as a choice."""
    obj = prompts.extract_json_object(text)
    value = obj.get("answer") if isinstance(obj, dict) else None
    if value is not None:
        found = prompts.parse_choice(str(value), question.choices)
        if found is not None:
            return found
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return prompts.parse_choice(lines[-1], question.choices) if lines else None


def stop_in_reply(text: str) -> bool | None:
    """The verdict of a stop follow-up: its JSON ``stop``, else a yes / no reply."""
    obj = prompts.extract_json_object(text)
    value = obj.get("stop") if isinstance(obj, dict) else None
    if value is not None:
        return yes_no(str(value), reply=True)
    return prompts.parse_stop(text) if prompts.parse_stop(text) is not None else yes_no(text, reply=True)


def mentioned_choice(text: str, question: EpisodeTask) -> str | None:
    """The option the reasoning names last: "(B)", "option B", "answer: B" or an option's text."""
    letters = letters_of(question)
    best: tuple[int, str] | None = None
    pattern = r"\(([A-Z])\)|\b(?:option|choice|answer(?: is)?)\s*:?\s*\(?([A-Z])\b"
    for m in re.finditer(pattern, text, flags=re.IGNORECASE):
        letter = (m.group(1) or m.group(2) or "").upper()
        if letter in letters and (best is None or m.start() >= best[0]):
            best = (m.start(), letter)
    low = text.lower()
    for i, choice in enumerate(question.choices or ()):
        c = choice.strip().lower()
        if not c:
            continue
        for m in re.finditer(rf"(?<![a-z0-9]){re.escape(c)}(?![a-z0-9])", low):
            if best is None or m.start() > best[0]:
                best = (m.start(), letters[i])
    return None if best is None else best[1]


def short_answer(text: str) -> str | None:
    """The first non-empty line of an open follow-up reply, without an "Answer:" label."""
    for line in text.strip().splitlines():
        line = re.sub(r"^\W*answer\W*:\s*", "", line.strip(), flags=re.IGNORECASE).strip(" *\"'")
        if line:
            return line
    return None
