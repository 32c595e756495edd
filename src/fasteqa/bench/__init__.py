"""Benchmarks: loaders for every supported format, the procedural question generator, metrics and
open-answer judging (docs/formats.md §3, §4)."""

from fasteqa.bench.loaders import load_benchmark, parse_spec

__all__ = ["load_benchmark", "parse_spec"]
