"""One structured request per view for the roles that read the same caption on a text-only
endpoint (``OpenAIConfig.joint_view``): the rooms in view, yes / no per target and yes / no for
the question, as one JSON object, instead of one request for the rooms, one per target and one
for the question.

p("yes") of each target and of the question comes from the log-probabilities of the reply's
yes / no tokens when the server returns them (in the order of the schema's keys), else from the
values themselves (1.0 / 0.0, counted as ``p_yes_text``).
"""

from __future__ import annotations

from collections.abc import Sequence

QUESTION_KEY = "answers_question"


def target_key(index: int) -> str:
    return f"target_{index + 1}"


def view_schema(vocabulary: Sequence[str], n_targets: int) -> dict:
    """{"rooms": [room types], "target_1": yes|no, ..., "answers_question": yes|no}."""
    yes_no = {"type": "string", "enum": ["yes", "no"]}
    rooms = {"type": "array", "items": {"type": "string", "enum": list(vocabulary)}}
    props: dict[str, object] = {"rooms": rooms}
    props.update({target_key(i): yes_no for i in range(n_targets)})
    props[QUESTION_KEY] = yes_no
    return {"type": "object", "properties": props, "required": list(props), "additionalProperties": False}


def view_fields(vocabulary: Sequence[str], targets: Sequence[str], question: str, caption: str) -> dict:
    """The fields of the ``view_text`` prompt."""
    keys = [target_key(i) for i in range(len(targets))]
    return {
        "question": question,
        "target_lines": "\n".join(f"- {k}: {t}" for k, t in zip(keys, targets, strict=True)) or "(none)",
        "target_keys": ", ".join(f'"{k}"' for k in keys) or '(no "target_..." keys)',
        "rooms": ", ".join(vocabulary),
        "caption": caption,
    }


def view_max_tokens(n_targets: int) -> int:
    """Enough for the rooms and one yes / no per target and for the question."""
    return 48 + 8 * n_targets


def read_view(obj: dict, n_targets: int) -> tuple[list, list[bool], bool] | None:
    """(rooms named, yes per target, yes for the question) of a reply's JSON object; None when it
    lacks a value or one is neither yes nor no."""
    rooms = obj.get("rooms")
    said = [obj.get(target_key(i)) for i in range(n_targets)] + [obj.get(QUESTION_KEY)]
    if not isinstance(rooms, list) or any(str(v).strip().lower() not in ("yes", "no") for v in said):
        return None
    yes = [str(v).strip().lower() == "yes" for v in said]
    return rooms, yes[:-1], yes[-1]
