"""An episode that ends "explored" has seen at least 95 % of the house's reachable floor.

Generated houses (primitive assets, 160x120 camera), a question nothing answers so that the agent
explores until its map offers no goal, a budget large enough for that (100 · sqrt(area), capped at
80 steps); coverage is measured against the simulator's navigation grid (the reachable floor of
the storey, eroded by the agent radius). CI runs 12 houses (about 15 s); the 200-house run
(about 4 min on one core) is marked slow and runs only when FASTEQA_SLOW=1:

    FASTEQA_SLOW=1 pytest tests/agent/test_explored_coverage.py -m slow
"""

from __future__ import annotations

import os

import pytest
from coverage_helpers import run_coverage

MIN_COVERAGE = 0.95


def _check(seeds) -> None:
    results = run_coverage(seeds)
    short = [(r.seed, round(r.coverage, 3)) for r in results
             if r.stop_reason == "explored" and r.coverage < MIN_COVERAGE]
    assert not short, f"ended 'explored' below {MIN_COVERAGE:.0%} of the reachable floor: {short}"


@pytest.mark.slow
def test_explored_means_covered_ci() -> None:
    _check(range(7000, 7012))


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("FASTEQA_SLOW"), reason="200 houses: set FASTEQA_SLOW=1")
def test_explored_means_covered_200_houses() -> None:
    _check(range(200))
