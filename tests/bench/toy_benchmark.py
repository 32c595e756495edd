"""TEST DOUBLE: a benchmark kind defined outside the package and registered with one call. A toy
file holds one ``question|choice;choice;...|LETTER`` per line; every scene is procedural house 1."""

from __future__ import annotations

from pathlib import Path

from fasteqa.bench.registry import register_benchmark
from fasteqa.errors import DataFormatError
from fasteqa.types import Question


def load_toy(path: str) -> list[Question]:
    questions = []
    for line_no, text in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        parts = text.split("|")
        if len(parts) != 3:
            raise DataFormatError("expected question|choices|letter", path, line_no)
        question, choices, letter = parts
        questions.append(
            Question(
                question_id=f"toy-{line_no}",
                scene_id="procedural:1",
                question=question,
                choices=tuple(choices.split(";")),
                answer=letter,
                benchmark="toy-bench",
            )
        )
    return questions


SPEC = register_benchmark(
    "toy-bench",
    "toy_benchmark:load_toy",
    metric="choice",
    syntax="toy-bench:TXT",
    help="test double: one multiple-choice question per line",
    replace=True,
)
