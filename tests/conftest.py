"""Fixtures shared by the test packages and the performance harnesses under benchmarks/, and the
``--fast`` inner loop (``make test-fast``).

``--fast`` runs what a change to the core needs in about a minute on two cores: the tests marked
``slow`` are deselected, and torch, transformers, Ray and Selenium (the browser tests) are made
unimportable for the session, so that their tests skip through ``pytest.importorskip`` exactly as
on a machine without those extras. ``make test`` (what CI runs) runs everything.
"""

import sys
from importlib.abc import MetaPathFinder
from pathlib import Path

# Synthetic box houses and the whole-volume TSDF reference (test and benchmark fixtures, not
# library code) live in tests/fixtures/.
sys.path.insert(0, str(Path(__file__).parent / "fixtures"))

HEAVY_MODULES = ("torch", "transformers", "ray", "selenium")
"""What ``--fast`` keeps out: importing them (or their tests' set-up) costs more than the tests."""


class _Unimportable(MetaPathFinder):
    """Makes ``HEAVY_MODULES`` raise ModuleNotFoundError as if not installed (a ``None`` in
    sys.modules would not do: libraries such as scipy look there for torch)."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname.partition(".")[0] in HEAVY_MODULES:
            raise ModuleNotFoundError(f"No module named {fullname!r} (kept out by --fast)", name=fullname)
        return None


def pytest_addoption(parser):
    parser.addoption(
        "--fast",
        action="store_true",
        help="the inner loop: deselect the tests marked slow and skip those of torch, Ray and Chromium",
    )


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running tests (deselected by --fast and -m 'not slow')")
    if not config.getoption("--fast"):
        return
    sys.meta_path.insert(0, _Unimportable())  # ``import torch`` fails: importorskip skips
    expr = config.option.markexpr
    config.option.markexpr = f"({expr}) and not slow" if expr else "not slow"
