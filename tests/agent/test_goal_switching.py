"""Goal switching in the frontier queue: the frontier walked toward stays the goal while its score
is close to the best (agent.frontier_hysteresis)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from fasteqa.agent import build_policy
from fasteqa.agent.exploration import Action, DoorwayFrontiers
from fasteqa.mapping import Frontier
from fasteqa.perception.factory import build_perception
from fasteqa.records import ActionKind, StepType
from fasteqa.types import EpisodeTask


@dataclass
class QueueMapper:
    """The doorway and frontier queues as lists; visited places as (xy, radius)."""

    doors: list = field(default_factory=list)
    fronts: list = field(default_factory=list)
    visited: list = field(default_factory=list)

    def doorways(self):
        return [f for f in sorted(self.doors, key=lambda f: -f.score) if not self.is_visited(f.center_xy)]

    def frontiers(self):
        return [f for f in sorted(self.fronts, key=lambda f: -f.score) if not self.is_visited(f.center_xy)]

    def mark_visited(self, xy, radius_m=None):
        self.visited.append((tuple(xy), 1.0 if radius_m is None else radius_m))

    def is_visited(self, xy):
        return any(math.dist(xy, v) < r for v, r in self.visited)


def goal(xy, score, kind="doorway"):
    return Frontier(xy, kind, 10, score, np.zeros((0, 2), np.int64))


def walked_to(strategy, f):
    step_type = StepType.GLOBAL if f.kind == "doorway" else StepType.FRONTIER
    strategy.chosen(Action(ActionKind.MOVE, step_type, f.center_xy, legs_xy=np.array([f.center_xy]),
                           frontier_xy=f.center_xy))


def first(strategy, mapper):
    return next(iter(strategy.candidates(mapper))).center_xy


@pytest.mark.parametrize(("hysteresis", "kept"), [(0.0, False), (0.05, False), (0.2, True)])
def test_frontier_hysteresis_keeps_the_goal_while_its_score_is_close(hysteresis, kept):
    a, b = goal((4.0, 0.0), 0.6, "frontier"), goal((-4.0, 0.0), 0.5, "frontier")
    mapper = QueueMapper(fronts=[a, b])
    strategy = DoorwayFrontiers(leads_somewhere=False, hysteresis=hysteresis)
    assert first(strategy, mapper) == (4.0, 0.0)
    walked_to(strategy, b)  # say b was taken (a local step, a doorway, a blocked path...)
    assert first(strategy, mapper) == ((-4.0, 0.0) if kept else (4.0, 0.0))
    mapper.fronts = [goal((4.0, 0.0), 0.9, "frontier"), goal((-4.2, 0.1), 0.5, "frontier")]
    assert first(strategy, mapper) == (4.0, 0.0)  # a frontier far better wins all the same


def test_frontier_hysteresis_leaves_doorways_first():
    mapper = QueueMapper(doors=[goal((0.0, 6.0), 1.0)], fronts=[goal((4.0, 0.0), 0.6, "frontier")])
    strategy = DoorwayFrontiers(leads_somewhere=False, hysteresis=0.5)
    walked_to(strategy, mapper.fronts[0])
    assert first(strategy, mapper) == (0.0, 6.0)


def test_reset_forgets_the_last_goal(small_config):
    cfg = small_config.with_overrides({"agent.frontier_hysteresis": 0.2, "agent.doorway_commit": True})
    policy = build_policy(cfg, build_perception(cfg.perception))
    assert policy.strategy.hysteresis == 0.2
    walked_to(policy.strategy, goal((5.0, 0.0), 1.0))
    assert policy.strategy.last == ("doorway", (5.0, 0.0)) and policy.strategy.committed == (5.0, 0.0)
    policy.reset(EpisodeTask("q", "procedural:0", "What?"), seed=0)
    assert policy.strategy.last is None and policy.strategy.committed is None
