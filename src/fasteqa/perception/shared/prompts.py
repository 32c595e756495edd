"""Prompt templates (package data ``fasteqa/prompts/*.txt``) and the reading of model replies.

Templates use named ``{placeholder}`` fields: a brace followed by an identifier and a closing
brace. Any other brace (JSON examples such as ``{"rooms": [...]}``) is literal text, so examples
are written as real JSON and never need escaping. ``render`` fails with a ``ConfigError`` naming a
missing field. ``prompt_hashes`` gives the sha256 of every template for the run config.

The second half of the module turns free-form replies into values (JSON objects, "Answer: X"
lines, yes/no, 1..5 ratings) for every model backend, so that the OpenAI and Hugging Face
backends read replies the same way.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from functools import cache
from importlib import resources

from fasteqa.errors import ConfigError
from fasteqa.perception.lexical.lexicon import yes_no
from fasteqa.records import MemoryItem
from fasteqa.types import (
    CHOICE_LETTERS,
    QUESTION_TYPES,
    EpisodeTask,
    ParsedQuestion,
    Target,
    choice_letter,
    format_choices,
)

_FIELD = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
PACKAGE = "fasteqa.prompts"


def template_names() -> tuple[str, ...]:
    """Names of the packaged templates (file names without ``.txt``), sorted."""
    root = resources.files(PACKAGE)
    return tuple(sorted(p.name[:-4] for p in root.iterdir() if p.name.endswith(".txt")))


@cache
def load(name: str) -> str:
    """The text of the packaged template ``name``; ConfigError listing the valid names if unknown."""
    names = template_names()
    if name not in names:
        raise ConfigError(f"unknown prompt template {name!r}; valid: {', '.join(names)}")
    return resources.files(PACKAGE).joinpath(f"{name}.txt").read_text(encoding="utf-8")


def placeholders(text: str) -> set[str]:
    """The named fields a template text uses."""
    return set(_FIELD.findall(text))


def render_text(template: str, name: str = "<template>", **fields: object) -> str:
    """Fill the named fields of ``template``; ConfigError naming any field left without a value.
    Fields that the template does not use are ignored (user-supplied templates may omit some)."""
    missing = sorted(placeholders(template) - set(fields))
    if missing:
        raise ConfigError(f"prompt {name!r} needs field(s) {', '.join(missing)}; got {sorted(fields)}")
    return _FIELD.sub(lambda m: str(fields[m.group(1)]), template)


def render(name: str, **fields: object) -> str:
    """Render the packaged template ``name`` (see ``render_text``)."""
    return render_text(load(name), name=name, **fields)


# ----------------------------------------------------------------------------- prompt fields


def choices_text(choices: Sequence[str] | None) -> str:
    """Choices as "A. text; B. text" or "none (open question)"."""
    if not choices:
        return "none (open question: answer with a short phrase)"
    return format_choices(choices, sep="; ")


def answer_format(question: EpisodeTask) -> str:
    """What the final "Answer:" line must hold."""
    if question.choices:
        letters = ", ".join(CHOICE_LETTERS[: len(question.choices)])
        return f"the letter of one answer choice ({letters})"
    return "a short phrase that answers the question"


def kept_for(item: MemoryItem, parsed: ParsedQuestion) -> str:
    """What a memory view was kept for: its target's text, or "the question"."""
    k = item.target_index
    return parsed.targets[k].text if 0 <= k < len(parsed.targets) else "the question"


def image_notes(memory: Sequence[MemoryItem], parsed: ParsedQuestion, current: bool = False) -> str:
    """One line per image, in the order the images are attached."""
    lines = []
    for i, item in enumerate(memory):
        what = kept_for(item, parsed)
        lines.append(f"Picture {i + 1}: a view kept for '{what}' (step {item.step}).")
    if current:
        lines.append(f"Picture {len(memory) + 1}: the robot's current view.")
    return "\n".join(lines) if lines else "(no pictures were kept)"


def reasoner_fields(
    question: EpisodeTask,
    parsed: ParsedQuestion,
    memory: Sequence[MemoryItem],
    current: bool = False,
    comparison: str = "",
) -> dict[str, object]:
    """The fields of the ``stop``, ``answer`` and ``answer_no_cot`` templates. ``comparison``: a
    line for multi-target comparison questions (``prompt_sets.PromptSet.reasoner_fields``); the
    field holds it on a line of its own, or nothing."""
    return {
        "comparison": f"\n{comparison}" if comparison else "",
        "question": question.question,
        "choices": choices_text(question.choices),
        "targets": ", ".join(t.text for t in parsed.targets) or "(none)",
        "question_type": parsed.question_type,
        "n_images": len(memory) + (1 if current else 0),
        "image_notes": image_notes(memory, parsed, current),
        "answer_format": answer_format(question),
    }


def parser_fields(question: str, choices: Sequence[str] | None, rooms: Sequence[str]) -> dict[str, object]:
    """The fields of the ``parse_question`` template."""
    return {
        "question": question,
        "choices": choices_text(choices),
        "rooms": ", ".join(rooms),
        "question_types": ", ".join(QUESTION_TYPES),
    }


# ----------------------------------------------------------------------------- reading replies

_REFUSAL = re.compile(
    r"^\W*(i'?m sorry|sorry|i (?:am )?(?:can ?not|can't|won't|am unable to|'m unable to)|"
    r"i'?m (?:not able|unable) to|as an ai)\b",
    re.IGNORECASE,
)
_FENCE = re.compile(r"```(?:json|JSON)?\s*(.*?)```", re.DOTALL)


def is_refusal(text: str) -> bool:
    """True for replies such as "I'm sorry, but I can't help with that." (leading phrase only)."""
    return bool(_REFUSAL.match(text.strip().replace("\u2019", "'")))


def extract_json_object(text: str) -> dict | None:
    """Repair and parse a JSON object: the whole reply, else the inside of a code fence, else the
    first balanced ``{...}`` span. None when nothing parses to a dict."""
    candidates = [text.strip()]
    candidates += [m.strip() for m in _FENCE.findall(text)]
    span = _first_braced(text)
    if span is not None:
        candidates.append(span)
    for c in candidates:
        try:
            obj = json.loads(c)
        except ValueError:
            continue
        if isinstance(obj, dict):
            return obj
    return None


def _first_braced(text: str) -> str | None:
    """The first balanced {...} substring, respecting JSON strings; None if there is none."""
    start = text.find("{")
    while start != -1:
        depth, in_str, esc = 0, False, False
        for i in range(start, len(text)):
            ch = text[i]
            if in_str:
                if esc:
                    esc = False
                elif ch == "\\":
                    esc = True
                elif ch == '"':
                    in_str = False
            elif ch == '"':
                in_str = True
            elif ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
                if depth == 0:
                    return text[start : i + 1]
        start = text.find("{", start + 1)
    return None


def _norm(s: str) -> str:
    return re.sub(r"\s+", " ", s.strip().lower())


def parser_schema(vocabulary: Sequence[str]) -> dict:
    """JSON schema of the parser's reply (structured outputs): at least one target, rooms and a
    target's room from ``vocabulary`` (or null), the type one of ``QUESTION_TYPES``."""
    rooms = list(dict.fromkeys(vocabulary))
    return {
        "type": "object",
        "properties": {
            "targets": {
                "type": "array",
                "minItems": 1,
                "items": {
                    "type": "object",
                    "properties": {
                        "name": {"type": "string", "minLength": 1},
                        "room": {"anyOf": [{"type": "string", "enum": rooms}, {"type": "null"}]},
                    },
                    "required": ["name", "room"],
                    "additionalProperties": False,
                },
            },
            "rooms": {"type": "array", "items": {"type": "string", "enum": rooms}},
            "question_type": {"type": "string", "enum": list(QUESTION_TYPES)},
        },
        "required": ["targets", "rooms", "question_type"],
        "additionalProperties": False,
    }


def rooms_schema(vocabulary: Sequence[str]) -> dict:
    """JSON schema of the room classifier's reply: ``{"rooms": [...]}`` from ``vocabulary``."""
    return {
        "type": "object",
        "properties": {
            "rooms": {"type": "array", "items": {"type": "string", "enum": list(dict.fromkeys(vocabulary))}}
        },
        "required": ["rooms"],
        "additionalProperties": False,
    }


def parsed_question_from_json(obj: Mapping, vocabulary: Sequence[str], source: str) -> ParsedQuestion:
    """Validate the parser's JSON reply; ValueError when it is unusable (no targets, wrong types).
    Rooms outside ``vocabulary`` are dropped (also as target qualifiers); unknown types -> other."""
    vocab = {_norm(r): r for r in vocabulary}
    raw_targets = obj.get("targets")
    if not isinstance(raw_targets, list) or not raw_targets:
        raise ValueError("'targets' must be a non-empty list")
    targets = []
    for t in raw_targets:
        if isinstance(t, str):
            name, room = t, None
        elif isinstance(t, Mapping) and isinstance(t.get("name"), str):
            name, room = t["name"], t.get("room")
        else:
            raise ValueError(f"bad target {t!r}")
        room = vocab.get(_norm(room)) if isinstance(room, str) else None
        if _norm(name):
            targets.append(Target(name=_norm(name), room=room))
    if not targets:
        raise ValueError("no named target")
    raw_rooms = obj.get("rooms") or []
    if not isinstance(raw_rooms, list):
        raise ValueError("'rooms' must be a list")
    rooms = []
    for r in [*raw_rooms, *(t.room for t in targets if t.room)]:
        v = vocab.get(_norm(r)) if isinstance(r, str) else None
        if v is not None and v not in rooms:
            rooms.append(v)
    qtype = obj.get("question_type")
    qtype = _norm(qtype) if isinstance(qtype, str) else "other"
    return ParsedQuestion(
        targets=tuple(targets),
        rooms=tuple(rooms),
        question_type=qtype if qtype in QUESTION_TYPES else "other",
        source=source,
    )


def final_value(text: str, key: str) -> str | None:
    """The value of the last line that starts with ``key:`` (case-insensitive, markdown tolerated)."""
    pat = re.compile(rf"^[\s*#>_-]*{re.escape(key)}\s*[:\-]\s*(.+?)\s*$", re.IGNORECASE | re.MULTILINE)
    found = pat.findall(text)
    return found[-1].strip("*_` ") if found else None


def parse_stop(text: str) -> bool | None:
    """The decision of a ``stop`` reply ("Stop: yes" / "Stop: no"); None when there is none."""
    value = final_value(text, "stop")
    return None if value is None else yes_no(value, reply=True)


def parse_choice(value: str, choices: Sequence[str]) -> str | None:
    """A choice letter from "B", "(B)", "B. sofa" or the choice text itself; None if none fits."""
    v = value.strip()
    for i, c in enumerate(choices):
        if _norm(c) and _norm(c) == _norm(v.rstrip(".")):
            return choice_letter(i)
    # A capital letter may be followed by the choice text ("B sofa"); a lower-case one only by
    # punctuation, so that the article in "a lamp" is not read as choice A.
    m = re.match(r"^\(?([A-Z])\s*(?:[).:]|$|\s)", v) or re.match(r"^\(?([a-z])\s*(?:[).:]|$)", v)
    if m and m.group(1).upper() in CHOICE_LETTERS[: len(choices)]:
        return m.group(1).upper()
    return None


def parse_answer(text: str, question: EpisodeTask) -> str | None:
    """The answer of an ``answer`` reply: a letter for multiple choice (None if none can be read),
    the phrase of the "Answer:" line (or the last non-empty line) for open questions."""
    value = final_value(text, "answer")
    if question.choices:
        if value is not None:
            return parse_choice(value, question.choices)
        lines = [ln for ln in text.strip().splitlines() if ln.strip()]
        return parse_choice(lines[-1], question.choices) if len(lines) == 1 else None
    if value is not None:
        return value
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else None


def parse_score(text: str) -> int | None:
    """The 1..5 rating of a ``judge`` reply ("Score: N", "Mark: N", "Rating: N" on its own line,
    else the last "Score: N" inside a line, or a reply that is just the digit); None when there is
    none."""
    value = next((v for k in ("score", "mark", "rating") if (v := final_value(text, k)) is not None), None)
    if value is None:
        inline = re.findall(r"\bscore\s*[:\-]\s*\**\s*(\d+)", text, re.IGNORECASE)
        value = inline[-1] if inline else text.strip()
    m = re.match(r"^\D{0,3}([1-5])\b", value)
    return int(m.group(1)) if m else None


_YES = {"yes", "y", "true"}
_NO = {"no", "n", "false"}


def yes_probability(top_logprobs) -> float | None:
    """p(yes) = Σ p(yes-like) / (Σ p(yes-like) + Σ p(no-like)) over the alternatives of the first
    token that is not whitespace; None when no logprobs or neither kind of token is among them."""
    if not top_logprobs:
        return None
    for alternatives in top_logprobs:
        best = max(alternatives, key=lambda a: a[1]) if alternatives else ("", 0.0)
        if not best[0].strip():
            continue
        p_yes = p_no = 0.0
        for token, logprob in alternatives:
            word = re.sub(r"[^a-z]", "", token.lower())
            if word in _YES:
                p_yes += math.exp(logprob)
            elif word in _NO:
                p_no += math.exp(logprob)
        return p_yes / (p_yes + p_no) if p_yes + p_no > 0 else None
    return None


def vocabulary_mentions(text: str, vocabulary: Sequence[str]) -> list[str]:
    """Vocabulary entries named as whole words in ``text``, in order of appearance."""
    low = text.lower()
    found = []
    for v in vocabulary:
        m = re.search(rf"\b{re.escape(v.lower())}\b", low)
        if m:
            found.append((m.start(), v))
    return [v for _, v in sorted(found)]
