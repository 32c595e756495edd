"""The ablation suites of ``fasteqa ablate``: each is a titled list of rows, one preset per row, in
the paper's order. Adding a suite is one ``register_suite`` call (here, or in a module named
in ``$FASTEQA_PLUGINS``) (its presets must be registered
in ``fasteqa.agent.registry``); ``all`` is every registered suite in turn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.reference import DEVIATIONS
from fasteqa.agent.registry import BUDGET_SWEEP
from fasteqa.errors import ConfigError
from fasteqa.registry import load_plugins

ALL = "all"


@dataclass(frozen=True)
class SuiteRow:
    label: str
    """The row's name in the paper's table ("w/o CLIP", "k = 3")."""
    preset: str
    """The preset it runs (``DIR/<preset>/``); also the key of the paper's number."""


@dataclass(frozen=True)
class Suite:
    name: str
    title: str
    """The table's heading."""
    rows: tuple[SuiteRow, ...]
    setting: str = "setting"
    """The title of the first column (what the rows vary)."""
    layout: str = "ablation"
    """``ablation``: one table, the paper's number beside ours; ``peers``: the methods in the
    layout of the paper's Table 1 and Table 2 (``fasteqa.tables.peers``)."""


_SUITES: dict[str, Suite] = {}


LAYOUTS = ("ablation", "peers")


def register_suite(
    name: str,
    title: str,
    rows: Sequence[tuple[str, str]],
    setting: str = "setting",
    replace: bool = False,
    layout: str = "ablation",
) -> Suite:
    """Add a suite of (label, preset) rows, laid out as ``layout`` (``LAYOUTS``)."""
    if name == ALL:
        raise ConfigError(f"suite name {ALL!r} is reserved for every suite in turn")
    if name in _SUITES and not replace:
        raise ConfigError(f"suite {name!r} is already registered")
    if not rows:
        raise ConfigError(f"suite {name!r} has no rows")
    if layout not in LAYOUTS:
        raise ConfigError(f"suite {name!r}: unknown layout {layout!r}; valid: {', '.join(LAYOUTS)}")
    suite = Suite(name, title, tuple(SuiteRow(label, preset) for label, preset in rows), setting, layout)
    _SUITES[name] = suite
    return suite


def unregister_suite(name: str) -> None:
    _SUITES.pop(name, None)


def suite_names() -> tuple[str, ...]:
    """Every registered suite, then ``all``."""
    load_plugins()
    return (*_SUITES, ALL)


def get_suites(name: str) -> list[Suite]:
    """The suites ``name`` stands for (one, or every one for ``all``); ConfigError otherwise.
    Modules named in ``$FASTEQA_PLUGINS`` are imported first (they may register suites)."""
    load_plugins()
    if name == ALL:
        return list(_SUITES.values())
    if name not in _SUITES:
        raise ConfigError(f"unknown suite {name!r}; valid: {', '.join(suite_names())}")
    return [_SUITES[name]]


def suite_presets(suites: Sequence[Suite]) -> list[str]:
    """The presets of ``suites``, each once, in order."""
    return list(dict.fromkeys(row.preset for s in suites for row in s.rows))


register_suite(
    "table3",
    "Table 3: ablations of FAST-EQA's components",
    [
        ("w/o doorways", "no-doorways"),
        ("w/o CLIP", "no-clip"),
        ("w/o VLM", "no-vlm"),
        ("w/o CoT", "no-cot"),
        ("full", "fast-eqa"),
    ],
)
register_suite(
    "k",
    "Memory size k (views kept per target)",
    [(f"k = {k}", f"k{k}") for k in range(1, 7)],
    setting="k",
)
register_suite(
    "lambda",
    "Memory score weight λ (λ·CLIP + (1-λ)·p_VLM)",
    [
        ("λ = 0", "no-clip"),
        ("λ = 0.5", "lam0.5"),
        ("λ = 0.6", "lam0.6"),
        ("λ = 0.7", "fast-eqa"),
        ("λ = 1", "no-vlm"),
    ],
    setting="λ",
)
register_suite(
    "deviations",
    "Deviations from the reference code: fast-eqa with one field at the reference value",
    [
        ("fast-eqa (our defaults)", "fast-eqa"),
        *((f"{d.field} = {d.reference!r}", d.preset) for d in DEVIATIONS),
        ("reference (every field)", "reference"),
        ("fbe", "fbe"),
    ],
    setting="field at the reference value",
)
register_suite(
    "methods",
    "Methods on the shared stack: FAST-EQA, frontier exploration, Explore-EQA and the blind answer",
    [("fast-eqa", "fast-eqa"), ("fbe", "fbe"), ("explore-eqa", "explore-eqa"), ("blind", "blind")],
    setting="method",
)
register_suite(
    "peers",
    "The methods of the paper's Table 1 on the shared stack",
    [(p, p) for p in ("fast-eqa", "fbe", "explore-eqa", "fine-eqa", "3d-mem", "blind")],
    setting="method",
    layout="peers",
)
_BUDGET = AgentConfig.budget_factor  # the reference's, our default: the plain presets
register_suite(
    "budget",
    f"Step budget: FAST-EQA and FBE at the reference budget sqrt(area) x {_BUDGET:g} and tighter ones",
    [
        (f"{policy}, sqrt(area) x {f:g}", policy if f == _BUDGET else f"{policy}-budget{f:g}")
        for f in (*BUDGET_SWEEP, _BUDGET)
        for policy in ("fast-eqa", "fbe")
    ],
    setting="policy, step budget",
)
