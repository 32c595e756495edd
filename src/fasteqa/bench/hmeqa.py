"""HM-EQA and MT-HM3D question files (CSV) with their initial poses.

HM-EQA (Explore-EQA) columns: ``scene`` ("00797-99ML7CGPqsQ"), ``floor``, ``question``,
``choices`` (a Python list literal, parsed with ``ast.literal_eval``: choices contain commas),
``question_formatted``, ``answer`` (a letter), ``label`` (location, existence, state,
identification, count). MT-HM3D adds ``source_image`` and uses the labels Comparison,
Relationship, Attribute and Counting.

Initial poses (``scene_init_poses.csv``): ``scene_floor`` ("<scene>_<floor>"), ``init_x``,
``init_y``, ``init_z`` in habitat's y-up frame (metres; ``init_y`` is the height), and
``init_angle``: a rotation about habitat's +y axis in **radians** (the real file spans
[0.0017, 6.2802], i.e. [0, 2π); Explore-EQA builds its start quaternion with
``quat_from_angle_axis(init_angle, [0, 1, 0])``). It becomes ``Question.habitat_start`` with the
quaternion [cos(a/2), 0, sin(a/2), 0].
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

from fasteqa.bench.common import (
    check_answer_letter,
    habitat_start_from_y_angle,
    question_type_of,
    read_csv_rows,
    require_file,
)
from fasteqa.errors import DataFormatError
from fasteqa.types import HabitatStart, Question

HMEQA_COLUMNS = ("scene", "floor", "question", "choices", "answer", "label")
POSE_COLUMNS = ("scene_floor", "init_x", "init_y", "init_z", "init_angle")
DEFAULT_POSES_NAME = "scene_init_poses.csv"


def load_init_poses(path: str | Path) -> dict[str, HabitatStart]:
    """``scene_floor`` -> HabitatStart from an HM-EQA style init-pose CSV."""
    p = require_file(path)
    poses: dict[str, HabitatStart] = {}
    for line, row in read_csv_rows(p, POSE_COLUMNS):
        key = row["scene_floor"].strip()
        try:
            xyz = [float(row[c]) for c in ("init_x", "init_y", "init_z")]
            angle = float(row["init_angle"])
        except ValueError as e:
            raise DataFormatError(f"init pose is not numeric: {e}", str(p), line) from e
        if not all(math.isfinite(v) for v in [*xyz, angle]):
            raise DataFormatError("init pose is not finite", str(p), line)
        if key in poses:
            raise DataFormatError(f"duplicate scene_floor {key!r}", str(p), line)
        poses[key] = habitat_start_from_y_angle(xyz, angle)
    return poses


def parse_choices(text: str, path: Path, line: int) -> tuple[str, ...]:
    """Choices from a Python list literal like "['Yes', 'No, it is off']"."""
    try:
        value = ast.literal_eval(text.strip())
    except (ValueError, SyntaxError, MemoryError, RecursionError) as e:
        raise DataFormatError(f"choices are not a Python list literal: {text[:60]!r}", str(path), line) from e
    if not isinstance(value, (list, tuple)) or len(value) < 2:
        raise DataFormatError(
            f"choices must be a list of at least 2 options, got {text[:60]!r}", str(path), line
        )
    return tuple(str(c).strip() for c in value)


def _load(
    csv_path: str | Path,
    poses_path: str | Path | None,
    benchmark: str,
    extra_columns: tuple[str, ...] = (),
) -> list[Question]:
    p = require_file(csv_path)
    poses_file = Path(poses_path) if poses_path is not None else p.with_name(DEFAULT_POSES_NAME)
    if not poses_file.is_file():
        raise DataFormatError(
            f"init-pose file {poses_file} not found (give it as '{benchmark}:CSV,POSES_CSV')", str(p)
        )
    poses = load_init_poses(poses_file)
    questions: list[Question] = []
    for index, (line, row) in enumerate(read_csv_rows(p, HMEQA_COLUMNS + extra_columns)):
        scene, floor = row["scene"].strip(), row["floor"].strip()
        if not scene or not row["question"].strip():
            raise DataFormatError("empty scene or question", str(p), line)
        choices = parse_choices(row["choices"], p, line)
        letter = check_answer_letter(row["answer"], choices, p, line)
        start = poses.get(f"{scene}_{floor}")
        if start is None:
            raise DataFormatError(f"no initial pose for {scene}_{floor} in {poses_file}", str(p), line)
        label = row["label"].strip()
        qid = f"{benchmark}-{index:04d}"  # unique by construction
        questions.append(
            Question(
                question_id=qid,
                scene_id=scene,
                question=row["question"].strip(),
                choices=choices,
                answer=letter,
                category=question_type_of(label),
                label=label,
                habitat_start=start,
                benchmark=benchmark,
                floor=floor,
            )
        )
    return questions


def load_hm_eqa(csv_path: str | Path, poses_path: str | Path | None = None) -> list[Question]:
    """HM-EQA questions; init poses from ``poses_path`` or ``scene_init_poses.csv`` beside the CSV.
    question_id is "hm-eqa-<data row index, 4 digits>" (row 0 is the first line after the header)."""
    return _load(csv_path, poses_path, "hm-eqa")


def load_mt_hm3d(csv_path: str | Path, poses_path: str | Path | None = None) -> list[Question]:
    """MT-HM3D questions (HM-EQA columns plus ``source_image``); ids "mt-hm3d-<row>"."""
    return _load(csv_path, poses_path, "mt-hm3d", extra_columns=("source_image",))
