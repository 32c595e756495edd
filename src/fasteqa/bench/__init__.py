"""Benchmarks: loaders for every supported format, the procedural question generator, metrics and
open-answer judging (DESIGN §4.5, §4.6)."""

from fasteqa.bench.loaders import load_benchmark, parse_spec

__all__ = ["load_benchmark", "parse_spec"]
