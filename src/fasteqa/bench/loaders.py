"""``load_benchmark(spec)``: every benchmark format into ``fasteqa.types.Question`` objects.

Specs (the same as ``fasteqa eval --benchmark``; the kinds are those of
``fasteqa.bench.registry.BENCHMARKS``):

- ``FILE.jsonl`` or ``procedural:FILE.jsonl``: a procedural benchmark (docs/formats.md §3)
- ``hm-eqa:CSV`` or ``hm-eqa:CSV,POSES_CSV`` (poses default to ``scene_init_poses.csv`` beside it)
- ``mt-hm3d:CSV`` or ``mt-hm3d:CSV,POSES_CSV``
- ``express:JSON`` (EXPRESS-Bench), ``a-eqa:JSON`` or ``a-eqa:JSON,gt=PATHS_JSON`` (A-EQA with
  start poses; ground-truth path lengths from the rows' ``gt_dist`` or the side file)
- ``open-eqa:JSON`` or ``open-eqa:JSON,IDS_JSON`` (OpenEQA v0, optionally only the listed ids)

Malformed input raises ``DataFormatError`` naming the file and line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from fasteqa.bench.common import check_answer_letter, check_unique_ids, require_file
from fasteqa.bench.registry import BENCHMARKS, DEFAULT_KIND
from fasteqa.errors import DataFormatError
from fasteqa.registry import load_target
from fasteqa.types import QUESTION_TYPES, Pose, Question

PROCEDURAL_KEYS = ("question_id", "scene_id", "question", "answer", "category")


def _str_tuple(row: dict, key: str, path: Path, line: int) -> tuple[str, ...]:
    value = row.get(key) or []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise DataFormatError(f"{key} must be a list of strings, got {value!r}", str(path), line)
    return tuple(value)


def _procedural_question(row: Any, path: Path, line: int) -> Question:
    if not isinstance(row, dict):
        raise DataFormatError(f"expected a JSON object, got {type(row).__name__}", str(path), line)
    missing = [k for k in PROCEDURAL_KEYS if k not in row]
    if missing:
        raise DataFormatError(f"missing key(s) {', '.join(missing)}", str(path), line)
    for key in ("question_id", "scene_id", "question", "category"):
        if not isinstance(row[key], str) or not row[key]:
            raise DataFormatError(f"{key} must be a non-empty string, got {row[key]!r}", str(path), line)
    if row["category"] not in QUESTION_TYPES:
        raise DataFormatError(
            f"unknown category {row['category']!r}; valid: {', '.join(QUESTION_TYPES)}", str(path), line
        )
    choices = row.get("choices")
    if choices is not None:
        if not isinstance(choices, list) or len(choices) < 2 or not all(isinstance(c, str) for c in choices):
            raise DataFormatError(
                f"choices must be null or a list of >= 2 strings, got {choices!r}", str(path), line
            )
        answer = check_answer_letter(row["answer"], choices, path, line)
        choices = tuple(choices)
    else:
        if not isinstance(row["answer"], str) or not row["answer"].strip():
            raise DataFormatError("an open question needs a non-empty answer text", str(path), line)
        answer = row["answer"].strip()
    init_pose = None
    if row.get("init_pose") is not None:
        p = row["init_pose"]
        try:
            init_pose = Pose(float(p["x"]), float(p["y"]), float(p.get("yaw", 0.0)))
        except (TypeError, KeyError, ValueError) as e:
            raise DataFormatError(
                f"init_pose must be {{x, y, yaw}} numbers, got {p!r}", str(path), line
            ) from e
        if not all(math.isfinite(v) for v in (init_pose.x, init_pose.y, init_pose.yaw_rad)):
            raise DataFormatError(f"init_pose is not finite: {p!r}", str(path), line)
    gt = row.get("gt_path_length_m")
    if gt is not None and (not isinstance(gt, (int, float)) or not math.isfinite(gt) or gt < 0):
        raise DataFormatError(f"gt_path_length_m must be null or a number >= 0, got {gt!r}", str(path), line)
    evidence = row.get("evidence") or []
    if not isinstance(evidence, list) or not all(
        isinstance(e, int) and not isinstance(e, bool) for e in evidence
    ):
        raise DataFormatError(f"evidence must be a list of object ids, got {evidence!r}", str(path), line)
    generator = row.get("generator", 1)  # files written before the key existed: version 1
    if isinstance(generator, bool) or not isinstance(generator, int) or generator < 1:
        raise DataFormatError(f"generator must be a version number >= 1, got {generator!r}", str(path), line)
    benchmark = str(row.get("benchmark") or DEFAULT_KIND)
    if benchmark not in BENCHMARKS:
        raise DataFormatError(
            f"unknown benchmark {benchmark!r}; valid: {', '.join(BENCHMARKS.names())}", str(path), line
        )
    return Question(
        question_id=row["question_id"],
        scene_id=row["scene_id"],
        question=row["question"],
        choices=choices,
        answer=answer,
        category=row["category"],
        targets=_str_tuple(row, "targets", path, line),
        rooms=_str_tuple(row, "rooms", path, line),
        init_pose=init_pose,
        gt_path_length_m=None if gt is None else float(gt),
        evidence=tuple(evidence),
        extra_answers=_str_tuple(row, "extra_answers", path, line),
        benchmark=benchmark,
        label=row.get("label"),
        generator=generator,
    )


def load_procedural(path: str | Path) -> list[Question]:
    """A procedural benchmark ``.jsonl`` (one §4.5 row per line; blank lines are skipped)."""
    p = require_file(path)
    questions: list[Question] = []
    ids: list[tuple[str, int]] = []
    try:
        lines = p.read_text(encoding="utf-8-sig").splitlines()
    except UnicodeDecodeError as e:
        raise DataFormatError(f"not UTF-8 text: {e}", str(p)) from e
    for line_no, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        try:
            row = json.loads(text)
        except json.JSONDecodeError as e:
            raise DataFormatError(f"invalid JSON: {e.msg} (column {e.colno})", str(p), line_no) from e
        q = _procedural_question(row, p, line_no)
        questions.append(q)
        ids.append((q.question_id, line_no))
    check_unique_ids(ids, p)
    return questions


def parse_spec(spec: str) -> tuple[str, list[str]]:
    """(kind, files) of a benchmark spec; a bare path is procedural. ConfigError listing the
    registered kinds for an unknown one."""
    spec = spec.strip()
    kind, sep, rest = spec.partition(":")
    if not sep or (len(kind) == 1 and kind.isalpha()):  # a bare path (or a drive letter)
        return DEFAULT_KIND, [spec]
    kind = BENCHMARKS.get(kind).name
    files = [f.strip() for f in rest.split(",") if f.strip()]
    return kind, files


def load_benchmark(spec: str) -> list[Question]:
    """Load the questions of a benchmark spec (see the module docstring)."""
    kind, files = parse_spec(spec)
    member = BENCHMARKS.get(kind)
    positional, named = split_named(files)
    unknown = sorted(set(named) - set(member.options))
    if unknown:
        valid = ", ".join(f"{o}=FILE" for o in member.options) or "none"
        raise DataFormatError(f"{kind}: unknown option {unknown[0]}= in {spec!r}; valid: {valid}")
    if not 1 <= len(positional) <= member.max_files:
        raise DataFormatError(
            f"expected at most {member.max_files} comma-separated file(s), got {positional}"
        )
    questions: list[Question] = load_target(member.target)(*positional, **named)
    return questions


def split_named(files: list[str]) -> tuple[list[str], dict[str, str]]:
    """The plain files of a spec, and its ``NAME=FILE`` entries as {NAME: FILE}."""
    positional, named = [], {}
    for f in files:
        name, eq, value = f.partition("=")
        if eq and name.isidentifier():
            named[name] = value.strip()
        else:
            positional.append(f)
    return positional, named
