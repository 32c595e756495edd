"""The Explore-EQA baseline: value-weighted frontier sampling, confidence stopping, determinism."""

from dataclasses import dataclass

import numpy as np
import pytest
from agent_helpers import question_about

from fasteqa.agent import build_agent, build_policy
from fasteqa.agent.peers.explore_eqa import ExploreEQAPolicy, frontier_log_weights, sample_order
from fasteqa.agent.peers.explore_eqa_config import ExploreEQAConfig
from fasteqa.agent.registry import get_preset
from fasteqa.errors import ConfigError
from fasteqa.perception.factory import build_perception
from fasteqa.records import StopDecision
from fasteqa.sim.procedural import ProceduralSimulator


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(5, assets="primitive", camera=small_camera)
    yield s
    s.close()


def explore_config(small_config, **overrides):
    return small_config.with_overrides({"policy": "explore-eqa", **overrides})


def test_first_draw_follows_the_softmax_of_the_log_weights():
    rng = np.random.default_rng(7)
    log_w = np.log([1.0, 2.0, 4.0, 0.001])
    n = 20000
    first = np.bincount([sample_order(log_w, rng)[0] for _ in range(n)], minlength=4) / n
    expected = np.exp(log_w) / np.exp(log_w).sum()
    # 4 standard errors of a share estimated from 20,000 draws is under 0.015.
    assert np.allclose(first, expected, atol=0.015)
    order = sample_order(log_w, rng)
    assert sorted(order.tolist()) == [0, 1, 2, 3]  # without replacement


def two_frontiers(value_top: float):
    """Explored left half of a 60x60 grid; frontier centres at (15, 29) and (45, 29), the agent
    between them; value ``value_top`` on the half i < 30 (around the first frontier)."""
    explored = np.zeros((60, 60), bool)
    explored[:, :30] = True
    free = explored.copy()
    value = np.zeros((60, 60))
    value[:30, :] = value_top
    return explored, free, value, [(15, 29), (45, 29)], (30, 20)


def test_value_terms_raise_the_weight_of_frontiers_near_relevant_views():
    cfg = ExploreEQAConfig()
    explored, free, value, cells, agent = two_frontiers(0.4)
    log_w = frontier_log_weights(explored, free, value, cells, agent, 0.1, cfg)
    # Same geometry, value 0.4 at the first frontier and all along its ray into unexplored space:
    # 0.4 / value_temperature + 0.4 / value_direction_temperature more in log weight.
    assert log_w[0] - log_w[1] == pytest.approx(0.4 / 0.5 + 0.4 / 0.5)
    flat = frontier_log_weights(explored, free, value, cells, agent, 0.1, cfg, use_value=False)
    assert flat[0] == pytest.approx(flat[1])
    # The ray into the unexplored half starts on the (explored, free) frontier cell: 29 of its 30
    # cells (3 m) are unexplored, 1 of the 10 cells checked for free space (1 m) is free; the
    # agent is 1.75 m away.
    d = np.hypot(15, 9) * 0.1
    assert flat[0] == pytest.approx(29 / 30 / 0.2 + 0.1 / 2.0 - d / 10.0)


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="agent.explore_eqa.value_temperature must be > 0, got 0"):
        ExploreEQAConfig(value_temperature=0)
    with pytest.raises(ConfigError, match="stop_confidence must be in"):
        ExploreEQAConfig(stop_confidence=1.5)
    with pytest.raises(ConfigError, match="value_free_steps must be an integer >= 0, got -1"):
        ExploreEQAConfig(value_free_steps=-1)
    with pytest.raises(ConfigError, match="unknown agent.explore_eqa.value_update 'sum'"):
        ExploreEQAConfig(value_update="sum")


def test_preset_builds_the_policy(small_config):
    config = get_preset("explore-eqa")
    assert config.policy == "explore-eqa"
    policy = build_policy(config, build_perception(config.perception))
    assert isinstance(policy, ExploreEQAPolicy) and policy.base.local is None
    assert policy.base.strategy is policy.strategy and policy.strategy.values is policy.values


def trajectory(result):
    return [(s.pose, s.action, s.step_type, s.goal) for s in result.steps]


def test_same_seed_same_trajectory_and_the_value_map_is_filled(sim, small_config):
    config = explore_config(small_config, **{"agent.max_steps": 12})
    q = question_about(sim, "toilet", qid="ee-det")
    runs = []
    for _ in range(2):
        agent = build_agent(config, build_perception(config.perception))
        agent.perception.bind_scene(sim.metadata)
        runs.append((agent.run(sim, q.task()), agent.policy))
    (a, policy), (b, _) = runs
    assert trajectory(a) == trajectory(b) and a.answer == b.answer
    assert sum(s.step_type == "frontier" for s in a.steps) >= 2
    # Views with p(yes) > 0 were projected onto the map, and every value is a probability.
    assert any(s.vqa_score > 0 for s in a.steps)
    assert policy.values.value.max() > 0 and policy.values.value.min() >= 0
    assert policy.values.value.max() <= 1 and policy.values.views.max() >= 2


@dataclass
class FixedConfidence:
    """A stop decider that is never sure by its yes / no but reports a fixed confidence."""

    confidence: float | None
    asked: int = 0

    def should_stop(self, question, parsed, memory, current=None):
        self.asked += 1
        return StopDecision(False, "fixed", self.confidence)


def run_with_decider(sim, config, decider):
    perception = build_perception(config.perception)
    reasoner = perception.reasoner
    decider.answer = reasoner.answer
    perception.reasoner = decider
    perception.bind_scene(sim.metadata)
    return build_agent(config, perception).run(sim, question_about(sim, "bed", qid="ee-stop").task())


@pytest.mark.parametrize(
    ("confidence", "threshold", "stops"), [(0.7, 0.6, True), (0.7, 0.8, False), (None, 0.1, False)]
)
def test_stops_when_the_confidence_reaches_the_threshold(sim, small_config, confidence, threshold, stops):
    config = explore_config(
        small_config, **{"agent.max_steps": 3, "agent.explore_eqa.stop_confidence": threshold}
    )
    decider = FixedConfidence(confidence)
    result = run_with_decider(sim, config, decider)
    assert decider.asked >= 1
    if stops:  # at the first check after the first step (agent.min_steps_before_stop)
        assert result.stop_reason == "decider" and result.steps[-1].action == "stop"
        assert sum(s.counts_toward_budget for s in result.steps) == 1
    else:  # asked at every step from the first, never stopped
        assert result.stop_reason != "decider" and decider.asked >= 2


def test_stop_checks_only_on_good_views_when_not_every_step(sim, small_config):
    config = explore_config(
        small_config,
        **{
            "agent.max_steps": 3,
            "agent.explore_eqa.stop_every_step": False,
            "agent.stop_check_min_score": 1.0,  # no memory view reaches it: never asked
        },
    )
    decider = FixedConfidence(1.0)
    result = run_with_decider(sim, config, decider)
    assert decider.asked == 0 and result.stop_reason != "decider"


def test_preset_runs_end_to_end_from_the_command_line(tmp_path, capsys):
    from fasteqa import rundir
    from fasteqa.cli import main

    bench, out = tmp_path / "b.jsonl", tmp_path / "run"
    gen = ["bench", "generate", "--houses", "1", "--seed", "0", "--per-house", "2", "--out", str(bench), "-q"]
    assert main(gen) == 0
    cheap = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=4"]
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--preset", "explore-eqa", "--quiet"]
    assert main([*argv, "--no-record", *cheap]) == 0
    rows = rundir.read_results(out / "results.jsonl")
    assert len(rows) == 2 and [r["error"] for r in rows] == [None, None]
    assert all(r["max_steps"] == 4 and 1 <= r["steps"] <= 4 for r in rows)
    # The stop decider is asked at every exploration step (a stop ends the episode early).
    assert all(r["model_calls"].get("stop", 0) >= min(r["steps"], 4) - 1 for r in rows)
    saved = (out / "config.json").read_text()
    assert '"policy": "explore-eqa"' in saved and '"explore_eqa"' in saved
