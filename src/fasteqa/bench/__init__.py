"""Benchmarks: loaders for every supported format, metrics and open-answer judging (docs/formats.md
§3, §4); the procedural question generator is in ``procedural/`` (imported only when used: it
imports the simulator)."""

from fasteqa.bench.loaders import load_benchmark, parse_spec

__all__ = ["load_benchmark", "parse_spec"]
