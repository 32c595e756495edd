"""The names the command line offers for each family (choices of options and their help).

Each family's names come from one function here, so moving a family to its registry is a one-line
change in that function. The lookups are lazy (``Names``, ``LazyText``): ``fasteqa --help`` and
commands that do not need a family never import it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import cache


@cache
def policy_names() -> tuple[str, ...]:
    """Exploration policies (``fasteqa.agent.registry.POLICIES``)."""
    from fasteqa.agent.registry import POLICIES

    return POLICIES.names()


@cache
def preset_names() -> tuple[str, ...]:
    """Named presets (``fasteqa.agent.registry.PRESETS``)."""
    from fasteqa.agent.registry import PRESETS

    return PRESETS.names()


@cache
def simulator_kinds() -> tuple[str, ...]:
    """Simulator kinds (to become ``fasteqa.sim.registry.SIMULATORS.names()``)."""
    from fasteqa.runner.simulators import SIM_KINDS

    return tuple(SIM_KINDS)


@cache
def perception_backends() -> Mapping[str, tuple[str, ...]]:
    """Perception backends and the roles each can serve (to become
    ``{s.name: s.roles for s in fasteqa.perception.registry.BACKENDS}``)."""
    from fasteqa.perception.config import BACKEND_ROLES

    return dict(BACKEND_ROLES)


@cache
def benchmark_kinds() -> tuple[str, ...]:
    """Benchmark kinds (to become ``fasteqa.bench.registry.BENCHMARKS.names()``)."""
    from fasteqa.bench.metrics import BENCHMARK_KINDS

    return tuple(BENCHMARK_KINDS)


def compact_names(names: Sequence[str]) -> str:
    """``["a", "k1", "k2", "k3"]`` -> ``"a, k1..k3"``: runs of three or more numbered names are
    shortened."""
    out: list[str] = []
    i = 0
    while i < len(names):
        j = i
        m = re.fullmatch(r"(.*?)(\d+)", names[i])
        if m:
            prefix, first = m.group(1), int(m.group(2))
            while j + 1 < len(names) and names[j + 1] == f"{prefix}{first + j + 1 - i}":
                j += 1
        if j - i >= 2:
            out.append(f"{names[i]}..{names[j]}")
        else:
            j = i
            out.append(names[i])
        i = j + 1
    return ", ".join(out)


class Names(Sequence[str]):
    """The choices of an option, looked up when argparse first needs them (a value to check,
    ``--help``, an error message)."""

    def __init__(self, names: Callable[[], Sequence[str]]):
        self._names = names

    def __getitem__(self, index):  # type: ignore[override]
        return self._names()[index]

    def __len__(self) -> int:
        return len(self._names())

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __contains__(self, value: object) -> bool:
        return value in self._names()


class LazyText:
    """A help text computed when ``--help`` is shown (``fasteqa.cli.parser`` resolves it)."""

    def __init__(self, text: Callable[[], str]):
        self._text = text

    def __str__(self) -> str:
        return self._text()


# What file each benchmark kind reads (until the benchmark registry says it).
_SPEC_FILES = {"procedural": "FILE.jsonl", "hm-eqa": "CSV", "mt-hm3d": "CSV"}


def benchmark_specs() -> list[str]:
    """The forms of a benchmark SPEC: ``FILE.jsonl``, ``hm-eqa:CSV``, ``express:JSON``, ..."""
    return [
        _SPEC_FILES["procedural"] if k == "procedural" else f"{k}:{_SPEC_FILES.get(k, 'JSON')}"
        for k in benchmark_kinds()
    ]
