"""Helpers shared by the benchmark loaders: file reading with line numbers, category mapping,
answer-letter checks and habitat start poses. Every problem raises ``DataFormatError`` naming the
file and, where it can be known, the line."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from fasteqa.errors import DataFormatError
from fasteqa.types import CHOICE_LETTERS, QUESTION_TYPES, HabitatStart

# Benchmark labels (lowercased) -> fasteqa.types.QUESTION_TYPES. Labels that already are question
# types (HM-EQA's location, existence, state, identification, count) map to themselves.
CATEGORY_MAP: dict[str, str] = {
    # MT-HM3D
    "comparison": "comparison",
    "relationship": "other",
    "counting": "count",
    # OpenEQA / A-EQA
    "object recognition": "identification",
    "object localization": "location",
    "attribute recognition": "attribute",
    "object state recognition": "state",
    "spatial understanding": "other",
    "functional reasoning": "other",
    "world knowledge": "other",
    # EXPRESS-Bench
    "object": "identification",
    "color": "attribute",
    "colour": "attribute",
    "knowledge": "other",
}


def question_type_of(label: str) -> str:
    """Map a benchmark's category label onto ``QUESTION_TYPES`` ("Counting" -> "count")."""
    key = " ".join(label.strip().lower().replace("_", " ").split())
    if key in QUESTION_TYPES:
        return key
    return CATEGORY_MAP.get(key, "other")


def require_file(path: str | Path) -> Path:
    """The path as a Path, or DataFormatError when it is not a readable file."""
    p = Path(path)
    if not p.is_file():
        raise DataFormatError("file not found", str(p))
    return p


def read_csv_rows(path: Path, required: Sequence[str]) -> Iterator[tuple[int, dict[str, str]]]:
    """Yield (line number where the record starts, row dict); checks the header has ``required``."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            try:
                header = next(reader)
            except StopIteration:
                raise DataFormatError("empty CSV file (no header)", str(path), 1) from None
            header = [h.strip() for h in header]
            missing = [c for c in required if c not in header]
            if missing:
                raise DataFormatError(f"missing column(s) {', '.join(missing)}", str(path), 1)
            last_line = reader.line_num
            for record in reader:
                start = last_line + 1
                last_line = reader.line_num
                if not record or all(not c.strip() for c in record):
                    continue
                if len(record) != len(header):
                    raise DataFormatError(
                        f"expected {len(header)} fields, got {len(record)}", str(path), start
                    )
                yield start, dict(zip(header, record, strict=True))
    except csv.Error as e:
        raise DataFormatError(f"malformed CSV: {e}", str(path)) from e
    except UnicodeDecodeError as e:
        raise DataFormatError(f"not UTF-8 text: {e}", str(path)) from e


def _line_of(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


def read_json_list(path: Path) -> list[tuple[int, Any]]:
    """Parse a top-level JSON array; return (line where each element starts, element)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        raise DataFormatError(f"not UTF-8 text: {e}", str(path)) from e
    decoder = json.JSONDecoder()
    n = len(text)

    def skip_ws(i: int) -> int:
        while i < n and text[i] in " \t\r\n":
            i += 1
        return i

    i = skip_ws(0)
    if i >= n or text[i] != "[":
        raise DataFormatError("expected a JSON list", str(path), _line_of(text, i))
    i = skip_ws(i + 1)
    items: list[tuple[int, Any]] = []
    if i < n and text[i] == "]":
        return items
    while True:
        try:
            obj, end = decoder.raw_decode(text, i)
        except json.JSONDecodeError as e:
            raise DataFormatError(f"invalid JSON: {e.msg}", str(path), e.lineno) from e
        items.append((_line_of(text, i), obj))
        i = skip_ws(end)
        if i < n and text[i] == ",":
            i = skip_ws(i + 1)
        elif i < n and text[i] == "]":
            if skip_ws(i + 1) != n:
                raise DataFormatError("unexpected data after the JSON list", str(path), _line_of(text, i))
            return items
        else:
            raise DataFormatError("invalid JSON: expected ',' or ']'", str(path), _line_of(text, i))


def require_keys(item: Any, keys: Sequence[str], path: Path, line: int) -> Mapping[str, Any]:
    """The item as a mapping with every key of ``keys``, else DataFormatError."""
    if not isinstance(item, Mapping):
        raise DataFormatError(f"expected a JSON object, got {type(item).__name__}", str(path), line)
    missing = [k for k in keys if k not in item]
    if missing:
        raise DataFormatError(f"missing key(s) {', '.join(missing)}", str(path), line)
    return item


def check_answer_letter(answer: str, choices: Sequence[str], path: Path, line: int) -> str:
    """The answer letter (upper case) after checking it names one of ``choices``."""
    letter = str(answer).strip().upper()
    valid = CHOICE_LETTERS[: len(choices)]
    if len(letter) != 1 or letter not in valid:
        raise DataFormatError(
            f"answer {answer!r} does not name one of the {len(choices)} choices ({', '.join(valid)})",
            str(path),
            line,
        )
    return letter


def as_floats(value: Any, n: int, what: str, path: Path, line: int) -> tuple[float, ...]:
    """A tuple of n finite floats from a list-like value, else DataFormatError."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError) as e:
        raise DataFormatError(f"{what} must be a list of {n} numbers, got {value!r}", str(path), line) from e
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise DataFormatError(f"{what} must be a list of {n} finite numbers, got {value!r}", str(path), line)
    return out


def habitat_start_from_y_angle(position: Sequence[float], angle_rad: float) -> HabitatStart:
    """Start pose from a habitat position and a rotation of ``angle_rad`` about habitat's +y (up)
    axis: quaternion [w, x, y, z] = [cos(a/2), 0, sin(a/2), 0]."""
    half = 0.5 * angle_rad
    return HabitatStart(
        position=(float(position[0]), float(position[1]), float(position[2])),
        rotation_wxyz=(math.cos(half), 0.0, math.sin(half), 0.0),
    )


def check_unique_ids(ids: Sequence[tuple[str, int]], path: Path) -> None:
    """DataFormatError on the first question id that occurs twice."""
    seen: dict[str, int] = {}
    for qid, line in ids:
        if qid in seen:
            raise DataFormatError(
                f"duplicate question id {qid!r} (first on line {seen[qid]})", str(path), line
            )
        seen[qid] = line
