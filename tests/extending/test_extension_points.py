"""The examples of docs/extending.md's "Extension points inside a member", run as written: each
``# example: NAME`` block is executed, then used the way the page says (through the agent, the
policy check or ``check_perception``); and the checkers reject what lacks a declared member."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fasteqa.agent import Agent
from fasteqa.agent.exploration import FrontierStrategy, check_strategy
from fasteqa.agent.policy import BasePolicy, FastEQAPolicy
from fasteqa.agent.registry import check_policy
from fasteqa.agent.stopping import check_stop_trigger
from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.perception.check import PerceptionContractError
from fasteqa.perception.factory import build_perception
from fasteqa.records import ActionKind, StepType, StopDecision
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import Question

DOC = Path(__file__).resolve().parents[2] / "docs" / "extending.md"
CONFIG = FastEQAConfig().with_overrides(
    {"camera.width": 160, "camera.height": 120, "agent.max_steps": 6, "agent.spin_views": 3}
)


def example(name: str) -> dict:
    """The namespace left by running the page's ``# example: NAME`` block."""
    blocks = re.findall(r"```python\n(# example: ([^\n]+)\n.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    code = next((text for text, title in blocks if title.strip() == name), None)
    assert code is not None, f"docs/extending.md has no '# example: {name}' block"
    namespace: dict = {"__name__": f"extending_{name.replace(' ', '_')}"}
    exec(compile(code, f"{DOC}:{name}", "exec"), namespace)  # noqa: S102 - the documentation's own code
    return namespace


class CountingDecider:
    """Wraps the reasoner: counts the stop questions and never stops."""

    def __init__(self, inner):
        self.inner, self.asked = inner, 0

    def should_stop(self, *args, **kwargs):
        self.asked += 1
        return StopDecision(False, "keep going")

    def answer(self, *args, **kwargs):
        return self.inner.answer(*args, **kwargs)


@pytest.fixture(scope="module")
def sim():
    s = ProceduralSimulator(0, assets="primitive", camera=CONFIG.camera)
    yield s
    s.close()


def episode(sim, policy, config=CONFIG, **agent_kwargs):
    perception = build_perception(config.perception)
    decider = CountingDecider(perception.reasoner)
    perception.reasoner = decider
    perception.bind_scene(sim.metadata)
    agent = Agent(policy, perception, config.agent, config.mapping, seed=0, **agent_kwargs)
    q = Question("x0", sim.scene_id, "Where is the bed?", ("bedroom", "kitchen"), "A", "location")
    return agent.run(sim, q.task()), decider


def test_a_frontier_strategy_of_ones_own(sim):
    ns = example("strategy")
    policy = ns["build_nearest"](CONFIG, None)
    check_policy(policy)
    result, _ = episode(sim, policy)
    assert any(s.step_type == StepType.FRONTIER for s in result.steps)  # it drove global exploration
    assert policy.strategy.here != (0.0, 0.0)  # the policy told it where the agent was


def test_spin_view_asks_at_every_counted_spin_view(sim):
    policy = example("spin_view")["SpinAndAsk"]()
    check_policy(policy)
    config = CONFIG.with_overrides({"agent.min_steps_before_stop": 0})
    _, decider = episode(sim, policy, config)
    assert decider.asked == 3  # the three spin views, and no exploration step


def test_a_stop_trigger_of_ones_own(sim):
    trigger = example("stop trigger")["AskEveryThirdStep"]()
    check_stop_trigger(trigger)
    policy = example("strategy")["build_nearest"](CONFIG, None)
    result, decider = episode(sim, policy, stop=trigger)
    assert trigger.calls >= 3 and decider.asked == trigger.calls // 3  # every third time it was asked


def test_a_memory_scorer_of_ones_own(sim):
    scorer = example("memory scorer")["best_of_both"]
    policy = example("strategy")["build_nearest"](CONFIG, None)
    result, _ = episode(sim, policy, memory_scorer=scorer)
    assert result.memory
    for item in result.memory:
        assert item.score == pytest.approx(max(item.clip_score, item.vqa_score))


def test_perception_hooks_are_checked():
    ns = example("perception hooks")
    assert ns["checked"] == ("judge", "target_relevance")
    broken = ns["ConstantRelevance"]()
    broken.max_concurrency = 0
    router = type("Broken", (), {"for_role": lambda self, role: broken})()
    with pytest.raises(PerceptionContractError, match="target_relevance: max_concurrency must be an int"):
        ns["check_perception"](router, ["target_relevance"])
    judge = ns["ExactJudge"]()
    judge.judge_kind = "oracle"
    with pytest.raises(PerceptionContractError, match="judge: judge_kind must be one of lexical, model"):
        ns["check_perception"](judge, ["judge"])


def test_a_policy_takes_extra_views_and_stops_on_its_own(sim):
    policy = example("looks")["LookBothWays"]()
    result, decider = episode(sim, policy)
    # the 3 spin views and the exploration views, each with its two extra views
    assert result.views >= 4 * 3 and result.views % 3 == 0 and result.glimpses == 0
    assert result.stopped and result.stop_reason == "policy"
    assert result.steps[-1].action == ActionKind.STOP and result.answer_source == "memory"


def test_the_checkers_name_what_is_missing():
    class NoSpinView:
        name, explores = "old", True

        def reset(self, task, seed): ...
        def observe(self, ctx): ...
        def decide(self, ctx): ...

    lacks = (
        r"policy NoSpinView lacks senses \(a bool or a tuple of role names\), spin_view, looks, own_answer: "
        r"subclass .*BasePolicy"
    )
    with pytest.raises(ConfigError, match=lacks):
        check_policy(NoSpinView())
    with pytest.raises(ConfigError, match="does not implement decide"):
        check_policy(BasePolicy())

    class Bare:
        name = "bare"

        def candidates(self, mapper):
            return []

    with pytest.raises(ConfigError, match=r"strategy Bare lacks reset, locate, prefer, chosen: subclass"):
        check_strategy(Bare())
    with pytest.raises(ConfigError, match="strategy Bare lacks"):
        FastEQAPolicy(Bare(), None, CONFIG.agent)
    with pytest.raises(ConfigError, match="does not implement candidates"):
        check_strategy(FrontierStrategy())
    with pytest.raises(ConfigError, match=r"stop trigger object lacks in_spin, asks"):
        check_stop_trigger(object())
    with pytest.raises(ConfigError, match="policy NoSpinView lacks senses"):
        Agent(NoSpinView(), build_perception(CONFIG.perception), CONFIG.agent, CONFIG.mapping)
