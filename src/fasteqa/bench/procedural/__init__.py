"""The procedural benchmark's question generator (the only part of ``bench`` that imports the
simulator): ``generator`` (``generate_benchmark``: houses in, questions out), ``templates``,
``templates_choice`` and ``templates_comparison`` (one builder per question category),
``question_facts`` (what a house holds, as the templates read it) and ``gt_paths`` (the
ground-truth path lengths on the navigation grid).

``generate_benchmark``, ``house_seeds`` and ``write_jsonl`` are loaded on first use, so that
importing this package (or ``fasteqa.bench``) does not import the simulator.
"""

from __future__ import annotations

from typing import Any

__all__ = ["generate_benchmark", "house_seeds", "write_jsonl"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from fasteqa.bench.procedural import generator

        return getattr(generator, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
