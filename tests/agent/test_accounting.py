"""The step accounting: the initial spin (views, counted toward the budget, stop-checked), the
area the budget comes from, and the loop's time without parsing and answering."""

import dataclasses
import math

import numpy as np
import pytest
from agent_helpers import question_about

from fasteqa.agent import build_agent
from fasteqa.agent.config import AgentConfig
from fasteqa.errors import ConfigError
from fasteqa.perception.factory import build_perception
from fasteqa.records import StopDecision
from fasteqa.runner.jobs import EpisodeJob
from fasteqa.runner.rows import build_row
from fasteqa.sim.procedural import ProceduralSimulator

OLD_SPIN = {"agent.spin_views": 6, "agent.spin_counts_as_steps": False}


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(3, assets="primitive", camera=small_camera)
    yield s
    s.close()


class StopAlways:
    """Wraps a reasoner: every stop question is answered "stop"; the frames asked are recorded."""

    def __init__(self, inner, frames):
        self.inner, self.frames = inner, frames

    def should_stop(self, task, parsed, views, obs):
        self.frames.append(obs.pose)
        return StopDecision(True, "enough")

    def answer(self, *args, **kwargs):
        return self.inner.answer(*args, **kwargs)


def run(sim, config, question, stop_always=False):
    perception = build_perception(config.perception)
    asked = []
    if stop_always:
        perception = dataclasses.replace(perception, reasoner=StopAlways(perception.reasoner, asked))
    perception.bind_scene(sim.metadata)
    return build_agent(config, perception).run(sim, question.task()), asked


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("spin_views", -1, "agent.spin_views must be an integer >= 0, got -1"),
        ("spin_views", 2.5, "agent.spin_views must be an integer >= 0, got 2.5"),
        ("spin_views", True, "agent.spin_views must be an integer >= 0, got True"),
        ("spin_counts_as_steps", "yes", "agent.spin_counts_as_steps must be true or false, got 'yes'"),
        ("budget_area", "floor", "agent.budget_area must be one of bbox, navigable, got 'floor'"),
    ],
)
def test_bad_accounting_values_are_rejected(key, value, match):
    with pytest.raises(ConfigError, match=match):
        AgentConfig(**{key: value})


def test_defaults_are_the_reference_accounting():
    cfg = AgentConfig()
    assert (cfg.spin_views, cfg.spin_counts_as_steps, cfg.budget_area) == (3, True, "bbox")
    assert cfg.budget_area_m2(40.0, 90.0) == 90.0
    assert dataclasses.replace(cfg, budget_area="navigable").budget_area_m2(40.0, 90.0) == 40.0


def test_bbox_area_is_the_box_of_the_navigable_cells(sim):
    grid = sim.metadata.nav_grid
    i, j = np.nonzero(grid.navigable)
    res = grid.resolution_m
    box = (i.max() - i.min() + 1) * res * (j.max() - j.min() + 1) * res
    assert sim.navigable_bbox_area_m2 == pytest.approx(box)
    b = sim.metadata.bounds
    assert sim.navigable_area_m2 < sim.navigable_bbox_area_m2 <= (b[0, 1] - b[0, 0]) * (b[1, 1] - b[1, 0])


def test_budget_comes_from_the_chosen_area(sim, small_config):
    q = question_about(sim, "sofa", qid="budget")
    capped = {"agent.stop_check_min_score": 1.0, "agent.local_relevance": False, "policy": "fbe"}
    for area, expected in (("bbox", sim.navigable_bbox_area_m2), ("navigable", sim.navigable_area_m2)):
        cfg = small_config.with_overrides({**capped, "agent.budget_area": area})
        agent = build_agent(cfg, build_perception(cfg.perception))
        assert agent.step_budget(sim) == int(math.sqrt(expected) * 3)
    assert int(math.sqrt(sim.navigable_bbox_area_m2) * 3) > int(math.sqrt(sim.navigable_area_m2) * 3)
    result, _ = run(sim, small_config.with_overrides({**capped, "agent.max_steps": 4}), q)
    assert result.budget_area_m2 == pytest.approx(sim.navigable_bbox_area_m2)


def test_counted_spin_views_spend_the_budget(sim, small_config):
    q = question_about(sim, "sofa", qid="spin-budget")
    no_stop = {"agent.stop_check_min_score": 1.0, "agent.max_steps": 2, "agent.local_relevance": False}
    result, _ = run(sim, small_config.with_overrides(no_stop), q)
    # 3 spin views 120° apart, each a step: a budget of 2 is spent inside the spin.
    assert [(s.step_type, s.counts_toward_budget) for s in result.steps] == [("spin", True)] * 2
    yaws = [s.pose.yaw_rad for s in result.steps]
    assert math.remainder(yaws[1] - yaws[0], 2 * math.pi) == pytest.approx(2 * math.pi / 3)
    old, _ = run(sim, small_config.with_overrides({**no_stop, **OLD_SPIN}), q)
    kinds = [(s.step_type, s.counts_toward_budget) for s in old.steps]
    assert kinds[:6] == [("spin", False)] * 6 and len(kinds) == 8
    assert all(counted for _, counted in kinds[6:])


def test_stop_decider_is_asked_after_counted_spin_views(sim, small_config):
    q = question_about(sim, "sofa", qid="spin-stop")
    ask = {"agent.stop_check_min_score": 0.0}  # every view that changes the memory asks
    result, asked = run(sim, small_config.with_overrides(ask), q, stop_always=True)
    # No stop before one counted step (min_steps_before_stop = 1): the 2nd spin view asks and stops.
    assert [(s.step_type, s.action) for s in result.steps] == [("spin", "turn"), ("spin", "stop")]
    assert result.stopped and result.stop_reason == "decider" and len(asked) == 1
    assert sum(s.counts_toward_budget for s in result.steps) == 1
    old, asked_old = run(sim, small_config.with_overrides({**ask, **OLD_SPIN}), q, stop_always=True)
    # Uncounted views: no stop check during the spin; the first exploration step cannot stop either.
    assert [s.step_type for s in old.steps[:6]] == ["spin"] * 6
    assert all(s.action == "turn" for s in old.steps[:6]) and len(old.steps) > 6
    assert old.stopped and len(asked_old) == 1


def test_loop_time_leaves_out_parse_and_answer(sim, small_config):
    config = small_config.with_overrides({"agent.max_steps": 3})
    q = question_about(sim, "bed")
    result, _ = run(sim, config, q)
    assert result.parse_time_s > 0 and result.answer_time_s > 0
    row = build_row(EpisodeJob(q, 0, 0, config, None), result, {}, 1.0)
    loop = sum(sum(s.timings_s.values()) for s in result.steps)
    assert row["loop_time_s"] == pytest.approx(loop, abs=1e-5) and row["frames"] == len(result.steps)
    # The per-stage totals keep the whole episode: loop + parse + answer (both in "reasoning").
    total = loop + result.parse_time_s + result.answer_time_s
    assert row["step_time_s"]["total"] == pytest.approx(total, abs=1e-5)
    reasoning = sum(s.timings_s["reasoning"] for s in result.steps)
    assert row["step_time_s"]["reasoning"] == pytest.approx(
        reasoning + result.parse_time_s + result.answer_time_s, abs=1e-5
    )
    assert row["steps"] == sum(s.counts_toward_budget for s in result.steps) >= 1
    assert row["budget_area_m2"] == pytest.approx(sim.navigable_bbox_area_m2)
