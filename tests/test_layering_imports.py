"""The import arrows between families point one way (docs/architecture.md; issue 25, item 3):
following the calls of ``fasteqa.tables`` (ablate, merge, rejudge) never enters
``fasteqa.evaluate`` (the public facade) or the command line, the run-directory format imports
neither the runner nor the reports, the runner never climbs back to the facade, and no module
depends on itself through module-level imports. Read from the source (imports inside functions
included), so a lazy import counts too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "fasteqa"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(name: str) -> str:
    """The module a dotted import names: itself, or the longest known module above it."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name


def _type_checking(node: ast.stmt) -> bool:
    """``if TYPE_CHECKING:``: imports for annotations only, never run."""
    return isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")


def _imports(module: str, top_level_only: bool = False) -> set[str]:
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    if top_level_only:  # module-level code, also inside ``try`` / ``if`` blocks (not TYPE_CHECKING's)
        nodes = [n for top in tree.body if not isinstance(top, (ast.FunctionDef, ast.ClassDef,
                 ast.AsyncFunctionDef)) and not _type_checking(top) for n in ast.walk(top)]  # fmt: skip
    out: set[str] = set()
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {_resolve(a.name) for a in node.names if a.name.startswith("fasteqa")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + [base]).strip(".")
            if not base.startswith("fasteqa"):
                continue
            for a in node.names:
                out.add(_resolve(f"{base}.{a.name}"))
    out.discard("")
    return out - {module}


UP = ("fasteqa.evaluate", "fasteqa.cli")
RULES = [
    ("fasteqa.tables", UP),
    ("fasteqa.rundir", ("fasteqa.runner", "fasteqa.report", "fasteqa.tables", *UP)),
    ("fasteqa.runner", ("fasteqa.tables", "fasteqa.report", *UP)),
    ("fasteqa.report", ("fasteqa.runner", "fasteqa.tables", *UP)),
]


@pytest.mark.parametrize("family, forbidden", RULES, ids=[r[0] for r in RULES])
def test_no_arrow_back_up(family: str, forbidden: tuple[str, ...]):
    bad = sorted(
        f"{m} imports {i}"
        for m in MODULES
        if m == family or m.startswith(family + ".")
        for i in _imports(m)
        if any(i == f or i.startswith(f + ".") for f in forbidden)
    )
    assert not bad, bad


def test_nothing_outside_the_command_line_imports_it():
    bad = sorted(
        f"{m} imports {i}"
        for m in MODULES
        if not m.startswith("fasteqa.cli") and m != "fasteqa.__main__"  # ``python -m fasteqa``
        for i in _imports(m)
        if i.startswith("fasteqa.cli")
    )
    assert not bad, bad


def test_no_import_cycle_at_module_level():
    graph = {m: _imports(m, top_level_only=True) for m in MODULES}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            # A package's __init__ re-exporting its own modules, imported back by one of them
            # (``from fasteqa.rundir import x`` inside fasteqa.rundir), is how Python packages work.
            if state.get(n) == 1 and not (m.startswith(n + ".")):
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert not cycles, cycles[:3]
