"""A toy benchmark kind, registered with one call: one "SCENE|question|choice;choice|LETTER" per
line; its scenes load in the toy simulator."""

from __future__ import annotations

from pathlib import Path

from fasteqa.bench.registry import register_benchmark
from fasteqa.errors import DataFormatError
from fasteqa.types import Question


def load(path: str) -> list[Question]:
    out = []
    for n, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), start=1):
        parts = line.split("|")
        if len(parts) != 4:
            raise DataFormatError("expected SCENE|question|choices|LETTER", path, n)
        scene, question, choices, letter = parts
        out.append(
            Question(f"toyq-{n}", scene, question, tuple(choices.split(";")), letter, benchmark="toyq")
        )
    return out


register_benchmark(
    "toyq",
    "toy_questions:load",
    metric="choice",
    simulator="toyworld",
    syntax="toyq:TXT",
    help="toy: SCENE|question|choices|LETTER lines",
    replace=True,
)
