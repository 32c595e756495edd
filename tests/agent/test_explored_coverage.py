"""An episode that ends "explored" has seen at least 95 % of the house's reachable floor.

Generated houses (primitive assets, 160x120 camera), a question nothing answers so that the agent
explores until its map offers no goal, a budget large enough for that (100 · sqrt(area), capped at
80 steps); coverage is measured against the simulator's navigation grid (the reachable floor of
the storey, eroded by the agent radius), with the default frontier order and with the weighted
frontier fallback (``dev-frontier-fallback``). CI runs 12 houses each (about 15 s); the 200-house
runs (about 4 min each on one core) are marked slow and run only when FASTEQA_SLOW=1:

    FASTEQA_SLOW=1 pytest tests/agent/test_explored_coverage.py -m slow
"""

from __future__ import annotations

import os

import pytest
from coverage_helpers import run_coverage

MIN_COVERAGE = 0.95


def _check(seeds, policy: str = "fast-eqa") -> None:
    results = run_coverage(seeds, policy=policy)
    short = [(r.seed, round(r.coverage, 3)) for r in results
             if r.stop_reason == "explored" and r.coverage < MIN_COVERAGE]
    assert not short, f"{policy}: ended 'explored' below {MIN_COVERAGE:.0%} of the reachable floor: {short}"


# The weighted frontier fallback (Explore-EQA's sampler, the reference's) used to end "explored"
# with a third of the floor seen: the visited marks of the goals it gave up hid whole rooms.
POLICIES = ["fast-eqa", "dev-frontier-fallback"]


def test_the_weighted_fallback_does_not_end_explored_with_floor_left() -> None:
    _check([135, 157], "reference")  # house 135 ended "explored" at 43 % of its floor


@pytest.mark.slow
@pytest.mark.parametrize("policy", POLICIES)
def test_explored_means_covered_ci(policy: str) -> None:
    _check(range(7000, 7012), policy)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("FASTEQA_SLOW"), reason="200 houses: set FASTEQA_SLOW=1")
@pytest.mark.parametrize("policy", POLICIES)
def test_explored_means_covered_200_houses(policy: str) -> None:
    _check(range(200), policy)
