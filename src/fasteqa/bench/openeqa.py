"""OpenEQA v0 and A-EQA question files (JSON lists of open questions).

OpenEQA v0 items: ``question_id``, ``question``, ``answer``, ``category`` (e.g. "object
recognition"), ``episode_history`` ("hm3d-v0/000-hm3d-BFRyYbPCCPE" or "scannet-v0/..."), optional
``extra_answers``. ``Question.scene_id`` is the ``episode_history`` verbatim. The A-EQA subset is
given as a JSON list of 184 question ids (``open-eqa:JSON,IDS_JSON``).

A-EQA items with start poses add ``position`` [x, y, z] and ``rotation`` quaternion [w, x, y, z]
in habitat's y-up frame; ``episode_history`` is the HM3D scene ("00826-BFRyYbPCCPE") and becomes
``scene_id``; ``object_id`` and ``class`` are ignored. An optional ``gt_dist`` (metres, the
reference's ``aeqa_questions-184-gtdist.json``) is the ground-truth path length; a side file
(``a-eqa:JSON,gt=PATHS_JSON``) gives it instead, as {question_id: metres} or as a list of items
with ``question_id`` and ``gt_dist``, and wins over the rows' values. The side file may list
more questions than the questions file (entries of other questions are ignored).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from fasteqa.bench.common import (
    as_floats,
    check_unique_ids,
    question_type_of,
    read_json_list,
    require_file,
    require_keys,
)
from fasteqa.errors import DataFormatError
from fasteqa.types import HabitatStart, Question

OPEN_EQA_KEYS = ("question_id", "question", "answer", "category", "episode_history")
A_EQA_KEYS = OPEN_EQA_KEYS + ("position", "rotation")


def _text(item: dict, key: str, path: Path, line: int) -> str:
    value = item[key]
    if not isinstance(value, str) or not value.strip():
        raise DataFormatError(f"{key} must be a non-empty string, got {value!r}", str(path), line)
    return value.strip()


def _extra_answers(item: dict, path: Path, line: int) -> tuple[str, ...]:
    value: Any = item.get("extra_answers") or ()
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise DataFormatError(f"extra_answers must be a list of strings, got {value!r}", str(path), line)
    return tuple(v.strip() for v in value)


def _question(item: dict, path: Path, line: int, benchmark: str, start: HabitatStart | None) -> Question:
    label = _text(item, "category", path, line)
    return Question(
        question_id=_text(item, "question_id", path, line),
        scene_id=_text(item, "episode_history", path, line),
        question=_text(item, "question", path, line),
        choices=None,
        answer=_text(item, "answer", path, line),
        category=question_type_of(label),
        label=label,
        habitat_start=start,
        extra_answers=_extra_answers(item, path, line),
        benchmark=benchmark,
    )


def load_question_ids(path: str | Path) -> list[str]:
    """A JSON list of question ids (e.g. OpenEQA's 184 A-EQA ids)."""
    p = require_file(path)
    ids = []
    for line, value in read_json_list(p):
        if not isinstance(value, str) or not value.strip():
            raise DataFormatError(f"question ids must be strings, got {value!r}", str(p), line)
        ids.append(value.strip())
    return ids


def load_open_eqa(json_path: str | Path, ids_path: str | Path | None = None) -> list[Question]:
    """OpenEQA v0 questions, optionally only those whose ids are listed in ``ids_path`` (in the
    file's order). An id in the list that is not in the questions file is an error."""
    p = require_file(json_path)
    questions: list[Question] = []
    ids: list[tuple[str, int]] = []
    for line, item in read_json_list(p):
        item = require_keys(item, OPEN_EQA_KEYS, p, line)
        q = _question(dict(item), p, line, "open-eqa", None)
        questions.append(q)
        ids.append((q.question_id, line))
    check_unique_ids(ids, p)
    if ids_path is None:
        return questions
    wanted = load_question_ids(ids_path)
    known = {q.question_id for q in questions}
    missing = [i for i in wanted if i not in known]
    if missing:
        raise DataFormatError(
            f"{len(missing)} listed question id(s) are not in {p}, e.g. {missing[0]!r}", str(ids_path)
        )
    keep = set(wanted)
    return [q for q in questions if q.question_id in keep]


def _metres(value: Any, what: str, path: Path, line: int | None = None) -> float:
    """A ground-truth path length: a finite number >= 0 (JSON booleans are not numbers)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value < 0:
        raise DataFormatError(f"{what} must be a number of metres >= 0, got {value!r}", str(path), line)
    return float(value)


def load_gt_paths(path: str | Path) -> dict[str, float]:
    """Ground-truth path lengths {question_id: metres} from a JSON object of that form, or from a
    JSON list of items with ``question_id`` and ``gt_dist`` (the reference's question file)."""
    p = require_file(path)
    if p.read_text(encoding="utf-8-sig").lstrip().startswith("["):
        out: dict[str, float] = {}
        for line, item in read_json_list(p):
            item = require_keys(item, ("question_id", "gt_dist"), p, line)
            qid = _text(dict(item), "question_id", p, line)
            out[qid] = _metres(item["gt_dist"], f"gt_dist of {qid!r}", p, line)
        return out
    try:
        data = json.loads(p.read_text(encoding="utf-8-sig"))
    except json.JSONDecodeError as e:
        raise DataFormatError(f"invalid JSON: {e.msg} (column {e.colno})", str(p), e.lineno) from e
    if not isinstance(data, dict):
        raise DataFormatError(
            f"expected a JSON object {{question_id: metres}} or a list, got {type(data).__name__}", str(p)
        )
    return {str(qid): _metres(v, f"the path length of {qid!r}", p) for qid, v in data.items()}


def gt_paths_usage(questions: list[Question], gt_path: str | Path) -> dict[str, Any]:
    """How a path-length side file covers ``questions``: {file, n_entries, n_used (entries of a
    question in the list), n_ignored (entries of other questions: the released file covers more
    than one split), n_questions_without (questions with no entry), questions_without (their ids,
    in file order)}."""
    paths = load_gt_paths(gt_path)
    known = {q.question_id for q in questions}
    used = sum(1 for qid in paths if qid in known)
    without = [q.question_id for q in questions if q.question_id not in paths]
    return {
        "file": str(gt_path),
        "n_entries": len(paths),
        "n_used": used,
        "n_ignored": len(paths) - used,
        "n_questions_without": len(without),
        "questions_without": without,
    }


def _with_gt_paths(questions: list[Question], gt_path: str | Path) -> list[Question]:
    """The side file's lengths on the questions it lists. The file may cover more questions than
    the split (the released path-length file covers 557 questions, the 184-question split fewer):
    entries of other questions are ignored; a file that covers none of them is the wrong file."""
    paths = load_gt_paths(gt_path)
    known = {q.question_id for q in questions}
    if paths and not known & set(paths):
        unknown = sorted(paths)
        raise DataFormatError(
            f"none of the {len(unknown)} question id(s) with a path length are in the questions file, "
            f"e.g. {unknown[0]!r}",
            str(gt_path),
        )
    return [
        dataclasses.replace(q, gt_path_length_m=paths[q.question_id]) if q.question_id in paths else q
        for q in questions
    ]


def load_a_eqa(json_path: str | Path, gt: str | Path | None = None) -> list[Question]:
    """A-EQA questions with habitat start poses, and ground-truth path lengths where a row has a
    ``gt_dist`` or the side file ``gt`` lists the question."""
    p = require_file(json_path)
    questions: list[Question] = []
    ids: list[tuple[str, int]] = []
    for line, item in read_json_list(p):
        item = require_keys(item, A_EQA_KEYS, p, line)
        position = as_floats(item["position"], 3, "position", p, line)
        rotation = as_floats(item["rotation"], 4, "rotation (w, x, y, z)", p, line)
        if sum(v * v for v in rotation) < 1e-12:
            raise DataFormatError("rotation quaternion is zero", str(p), line)
        start = HabitatStart(position=position, rotation_wxyz=rotation)  # type: ignore[arg-type]
        q = _question(dict(item), p, line, "a-eqa", start)
        if item.get("gt_dist") is not None:
            q = dataclasses.replace(q, gt_path_length_m=_metres(item["gt_dist"], "gt_dist", p, line))
        questions.append(q)
        ids.append((q.question_id, line))
    check_unique_ids(ids, p)
    return questions if gt is None else _with_gt_paths(questions, gt)
