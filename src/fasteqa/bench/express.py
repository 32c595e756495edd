"""EXPRESS-Bench question files (a JSON list of open questions with start and goal poses).

Items: ``episode_id``, ``trajectory_id`` (optional), ``scene_id`` ("hm3d/train/00006-HkseAnWCgqk"),
``type`` (the question category), ``question``, ``answer`` (a sentence), ``start_position``
[x, y, z], ``start_rotation`` [w, x, y, z] (habitat's y-up frame), ``goal_position``,
``goal_rotation``, ``geodesic_distance`` (metres, start to goal), ``step_length``, ``actions``.

``Question.scene_id`` is the last path component of ``scene_id`` ("00006-HkseAnWCgqk", as for
HM-EQA); ``question_id`` is "<episode_id>" or "<episode_id>-<trajectory_id>";
``gt_path_length_m`` is ``geodesic_distance`` (the l of E_path).
"""

from __future__ import annotations

import math
from pathlib import Path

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

EXPRESS_KEYS = (
    "episode_id",
    "scene_id",
    "type",
    "question",
    "answer",
    "start_position",
    "start_rotation",
    "geodesic_distance",
)


def load_express(json_path: str | Path) -> list[Question]:
    """EXPRESS-Bench questions."""
    p = require_file(json_path)
    questions: list[Question] = []
    ids: list[tuple[str, int]] = []
    for line, raw in read_json_list(p):
        item = require_keys(raw, EXPRESS_KEYS, p, line)
        for key in ("scene_id", "type", "question", "answer"):
            if not isinstance(item[key], str) or not item[key].strip():
                raise DataFormatError(f"{key} must be a non-empty string, got {item[key]!r}", str(p), line)
        position = as_floats(item["start_position"], 3, "start_position", p, line)
        rotation = as_floats(item["start_rotation"], 4, "start_rotation (w, x, y, z)", p, line)
        try:
            geodesic_m = float(item["geodesic_distance"])
        except (TypeError, ValueError) as e:
            raise DataFormatError(
                f"geodesic_distance must be a number, got {item['geodesic_distance']!r}", str(p), line
            ) from e
        if not math.isfinite(geodesic_m) or geodesic_m < 0:
            raise DataFormatError(
                f"geodesic_distance must be finite and >= 0, got {geodesic_m}", str(p), line
            )
        qid = str(item["episode_id"])
        if item.get("trajectory_id") is not None:
            qid = f"{qid}-{item['trajectory_id']}"
        label = item["type"].strip()
        questions.append(
            Question(
                question_id=qid,
                scene_id=item["scene_id"].strip().rstrip("/").split("/")[-1],
                question=item["question"].strip(),
                choices=None,
                answer=item["answer"].strip(),
                category=question_type_of(label),
                label=label,
                habitat_start=HabitatStart(position=position, rotation_wxyz=rotation),  # type: ignore[arg-type]
                gt_path_length_m=geodesic_m,
                benchmark="express",
            )
        )
        ids.append((qid, line))
    check_unique_ids(ids, p)
    return questions
