"""The stop check's options: no check when the memory did not change since the last one
(``agent.stop_skip_unchanged``) and the early-stop guard (``agent.stop_guard_min_score``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from agent_helpers import question_about

from fasteqa.agent import build_agent
from fasteqa.agent.config import AgentConfig, MemoryConfig
from fasteqa.agent.memory import BoundedMemory
from fasteqa.agent.stopping import guard_accepts
from fasteqa.errors import ConfigError
from fasteqa.perception.factory import build_perception
from fasteqa.records import StopDecision
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import Observation, Pose


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(3, assets="primitive", camera=small_camera)
    yield s
    s.close()


@pytest.fixture(scope="module")
def sim5(small_camera):
    s = ProceduralSimulator(5, assets="primitive", camera=small_camera)  # in-room look-arounds
    yield s
    s.close()


class Scripted:
    """A reasoner that always gives ``verdict`` and notes the memory it was asked about."""

    def __init__(self, inner, verdict: bool):
        self.inner, self.verdict, self.asked = inner, verdict, []

    def should_stop(self, question, parsed, memory, current=None):
        self.asked.append(tuple((m.target_index, m.step, round(m.score, 4)) for m in memory))
        return StopDecision(stop=self.verdict, reasoning="scripted")

    def answer(self, *a, **kw):
        return self.inner.answer(*a, **kw)


def run(sim, config, verdict: bool):
    perception = build_perception(config.perception)
    perception.bind_scene(sim.metadata)
    reasoner = Scripted(perception.reasoner, verdict)
    perception = dataclasses.replace(perception, reasoner=reasoner)
    result = build_agent(config, perception).run(sim, question_about(sim, "sofa").task())
    return result, reasoner


def test_bad_values_name_the_field():
    with pytest.raises(ConfigError, match="stop_guard_min_score"):
        AgentConfig(stop_guard_min_score=1.5)
    with pytest.raises(ConfigError, match="stop_guard_budget_fraction"):
        AgentConfig(stop_guard_budget_fraction=-0.1)
    with pytest.raises(ConfigError, match="stop_skip_unchanged"):
        AgentConfig(stop_skip_unchanged="yes")


def test_guard_needs_a_good_view_of_every_target_or_most_of_the_budget():
    memory = BoundedMemory(2, MemoryConfig(k=2, dedup=False))
    rgb, depth = np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32)
    view = Observation(rgb, depth, np.eye(4), np.eye(3), Pose(0, 0))
    memory.update(0, view, [0.9, 0.1], 0.1)  # target 0: 0.66, target 1: 0.1
    on = AgentConfig(stop_guard_min_score=0.5)
    assert guard_accepts(AgentConfig(), memory, steps=1, budget=20)  # off: always
    assert not guard_accepts(on, memory, steps=1, budget=20)
    assert guard_accepts(on, memory, steps=16, budget=20)  # 80 % of the budget spent
    memory.update(1, view, [0.1, 0.9], 0.1)
    assert guard_accepts(on, memory, steps=1, budget=20)


def test_unchanged_memory_is_not_asked_again(sim5, small_config):
    config = small_config.with_overrides({"agent.max_steps": 30})
    _, plain = run(sim5, config, verdict=False)
    repeats = sum(a == b for a, b in zip(plain.asked, plain.asked[1:], strict=False))
    assert repeats > 0  # today: the same memory is asked about again (look-arounds, spin views)
    _, skipping = run(sim5, config.with_overrides({"agent.stop_skip_unchanged": True}), verdict=False)
    assert all(a != b for a, b in zip(skipping.asked, skipping.asked[1:], strict=False))
    assert len(skipping.asked) == len(plain.asked) - repeats


def test_guard_turns_early_stops_down(sim, small_config):
    config = small_config.with_overrides({"agent.max_steps": 20})
    early, _ = run(sim, config, verdict=True)
    assert early.stop_reason == "decider" and early.steps[-1].step < 5
    guarded, asked = run(sim, config.with_overrides({"agent.stop_guard_min_score": 1.0}), verdict=True)
    counted = sum(s.counts_toward_budget for s in guarded.steps)
    assert len(asked.asked) > 1 and counted >= 0.8 * guarded.max_steps
