"""Explore-EQA's prompt points: letters on reachable frontier directions, LSV x GSV written on discs
where the points lie, the drawing, and the explore-eqa preset's two value sources."""

from dataclasses import dataclass, field

import numpy as np
import pytest
from agent_helpers import question_about

import fasteqa.agent.peers.prompt_points as pp
from fasteqa.agent import build_agent
from fasteqa.agent.peers.drawing import draw_points, glyph
from fasteqa.agent.peers.explore_eqa_config import ExploreEQAConfig, PromptPointsConfig
from fasteqa.agent.peers.prompt_points import PromptPoint, PromptPointValues, global_value, value_scale
from fasteqa.errors import ConfigError
from fasteqa.mapping import Mapper
from fasteqa.mapping.value_map import ValueMap
from fasteqa.perception.base import Choice
from fasteqa.perception.factory import build_perception
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.sim.procedural import ProceduralSimulator


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(5, assets="primitive", camera=small_camera)
    yield s
    s.close()


@dataclass
class FixedChooser:
    """Picks the first letter with probability 1 and records what it was shown."""

    shown: list = field(default_factory=list)

    def choose(self, prompt, options, views=(), targets=(), want_answer=False):
        self.shown.append((prompt, tuple(options), tuple(views)))
        return Choice(0, "", (1.0,) + (0.0,) * (len(options) - 1), tuple(range(len(options))))


class Sure:
    def p_yes(self, obs, question):
        return 1.0


def test_drawn_letters_are_discs_with_glyphs_and_nothing_else_changes():
    rgb = np.full((60, 80, 3), 100, np.uint8)
    out = draw_points(rgb, [("A", (20, 30)), ("B", (60, 30))], 10)
    assert out[30, 20 + 9].tolist() == [255, 255, 255] or out[30, 20 + 9].tolist() == [0, 0, 0]
    assert (out[20:41, 10:31] != 100).any(axis=2).sum() > 200  # the disc
    assert np.array_equal(out[:, 33:47], rgb[:, 33:47])  # between the discs: untouched
    assert np.array_equal(rgb, np.full((60, 80, 3), 100, np.uint8))  # a copy
    assert glyph("A").shape == (7, 5)
    with pytest.raises(ValueError, match="no glyph for 'Z'"):
        glyph("Z")


def test_values_go_on_discs_where_the_points_lie():
    mapper = Mapper.around((0.0, 0.0), 0.0)
    mapper.update((0.0, 0.0))
    cfg = PromptPointsConfig()
    values = ValueMap()
    scorer = PromptPointValues(values, cfg, FixedChooser(), Sure(), PromptSet())
    a = PromptPoint("A", (2.0, 0.0), (10, 10), (3.0, 0.0), 2.0)
    b = PromptPoint("B", (-2.0, 0.0), (50, 10), (-3.0, 0.0), 2.0)
    scorer.write(mapper, [a, b], np.array([0.8, 0.2]))
    ia, ja = mapper.to_cell(a.xy)
    ib, jb = mapper.to_cell(b.xy)
    assert values.value[ia, ja] == pytest.approx(0.8) and values.value[ib, jb] == pytest.approx(0.2)
    near = mapper.to_cell((2.0, 0.9))  # inside A's 1 m disc
    far = mapper.to_cell((2.0, 1.2))  # outside it
    assert values.value[near] == pytest.approx(0.8) and values.value[far] == 0.0
    assert values.value[mapper.to_cell((0.0, 0.0))] == 0.0  # between the discs: nothing
    # Explore-EQA's GSV, exp(p / 0.5) / 3; the map holds LSV·GSV over its largest value.
    assert global_value(0.0, cfg) == pytest.approx(1 / 3)
    assert value_scale(cfg) == pytest.approx(np.exp(2.0) / 3)


@pytest.mark.parametrize("free_space", [False, True])
def test_letters_lie_on_reachable_frontier_directions_and_values_where_they_point(
    sim, small_config, monkeypatch, free_space
):
    config = small_config.with_overrides(
        {
            "policy": "explore-eqa",
            "agent.max_steps": 10,
            "agent.explore_eqa.prompt_points.circle_radius_px": 6,
            "agent.explore_eqa.prompt_points.free_space_points": free_space,
        }
    )
    checked = []
    find = pp.find_prompt_points

    def checking(mapper, obs, here, cfg):
        points = find(mapper, obs, here, cfg)
        h, w = obs.depth.shape
        for p in points:
            assert mapper.maps.reachable[mapper.to_cell(p.xy)]  # a place the agent can walk to
            if p.frontier_xy is None:  # free floor in view, filled in only when asked for
                assert free_space and len(points) <= cfg.min_points
            else:
                path = mapper.plan(here, p.frontier_xy)  # on the way to its frontier, one step at most
                assert path is not None and _on_path(path, p.xy)
            assert 0.5 - 1e-6 <= np.hypot(p.xy[0] - here[0], p.xy[1] - here[1]) <= 3.0 + 1e-6
            u, v, _ = pp.project(np.array([*p.xy, pp.floor_height(mapper)]), obs)
            assert abs(u - p.pixel[0]) <= 0.5 and abs(v - p.pixel[1]) <= 0.5
            assert 6 <= p.pixel[0] < w - 6 and 6 <= p.pixel[1] < h - 6
        assert [p.label for p in points] == list("ABC"[: len(points)])
        assert [p.pixel[0] for p in points] == sorted(p.pixel[0] for p in points)  # left to right
        checked.append(len(points))
        return points

    monkeypatch.setattr(pp, "find_prompt_points", checking)
    perception = build_perception(config.perception)
    chooser = FixedChooser()
    perception.chooser = chooser
    perception.bind_scene(sim.metadata)
    agent = build_agent(config, perception)
    written = []
    write = agent.policy.points.write

    def recording(mapper, points, vals):
        before = agent.policy.values.value.copy()
        write(mapper, points, vals)
        written.append((mapper, points, vals, before, agent.policy.values.value.copy()))

    agent.policy.points.write = recording
    result = agent.run(sim, question_about(sim, "toilet", qid="pp").task())
    assert checked and max(checked) >= 2
    assert len(written) == len(chooser.shown) >= 1
    for mapper, points, vals, before, after in written:
        # Only the cells within 1 m of a point changed, and the point with the largest value rose.
        if before.shape != after.shape:
            continue
        changed = np.argwhere(before != after)
        centres = np.array([mapper.to_cell(p.xy) for p in points])
        d = (
            np.min(np.linalg.norm(changed[:, None, :] - centres[None], axis=2), axis=1)
            if len(changed)
            else []
        )
        assert np.all(np.asarray(d) <= 10.5)
        best = points[int(np.argmax(vals))]
        assert after[mapper.to_cell(best.xy)] >= before[mapper.to_cell(best.xy)]
    # the chooser saw the letters drawn on the view
    prompt, options, views = chooser.shown[0]
    assert [o.label for o in options] == list("ABC"[: len(options)]) and options[0].pixel is not None
    assert "walk" in prompt and len(views) == 1
    assert sum(s.model_calls.get("chooser", 0) for s in result.steps) == len(chooser.shown)


def _on_path(path, xy) -> bool:
    """Whether ``xy`` lies on a segment of the path (within 0.15 m)."""
    p = np.array(xy)
    for a, b in zip(path.waypoints_xy[:-1], path.waypoints_xy[1:], strict=True):
        ab = b - a
        t = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12), 0, 1)
        if np.hypot(*(a + t * ab - p)) < 0.15:
            return True
    return False


def test_config_rejects_bad_prompt_points():
    with pytest.raises(ConfigError, match="unknown agent.explore_eqa.values 'both'"):
        ExploreEQAConfig(values="both")
    with pytest.raises(ConfigError, match="min_points must be <= max_points, got 4 > 3"):
        PromptPointsConfig(min_points=4)
    with pytest.raises(ConfigError, match="max_points must be <= 8"):
        PromptPointsConfig(max_points=9)


def test_a_saved_run_without_the_field_resumes_with_the_projection():
    from fasteqa.agent.registry import get_preset
    from fasteqa.runner.evaluation import complete_config

    saved = get_preset("explore-eqa").to_dict()
    assert saved["agent"]["explore_eqa"]["values"] == "prompt_points"  # today's preset
    del saved["agent"]["explore_eqa"]["values"]  # a run directory of before
    del saved["agent"]["explore_eqa"]["prompt_points"]
    assert complete_config(saved)["agent"]["explore_eqa"]["values"] == "projection"
    # The same command now runs the prompt points: the run directory says how to resume it.
    from fasteqa import rundir

    old = {"benchmark": "b", "simulator": "procedural", "config": saved}
    now = {**old, "config": get_preset("explore-eqa").to_dict()}
    diff, _ = rundir.resume_difference(old, now, complete_config)
    assert "resumes only at 'projection'" in diff and "--set agent.explore_eqa.values=projection" in diff
    at_old = get_preset("explore-eqa").with_overrides({"agent.explore_eqa.values": "projection"})
    assert rundir.resume_difference(old, {**old, "config": at_old.to_dict()}, complete_config)[0] is None


def test_a_saved_run_without_view_roles_resumes_with_all_three():
    """A run directory of before ``agent.explore_eqa.view_roles`` (the loop ran all three per-view
    roles for explore-eqa) resumes only with them, and the refusal says how."""
    from fasteqa import rundir
    from fasteqa.agent.registry import get_preset
    from fasteqa.runner.evaluation import complete_config

    saved = get_preset("explore-eqa").to_dict()
    del saved["agent"]["explore_eqa"]["view_roles"]
    every = ["room_classifier", "target_relevance", "question_relevance"]
    assert complete_config(saved)["agent"]["explore_eqa"]["view_roles"] == every
    old = {"benchmark": "b", "simulator": "procedural", "config": saved}
    now = {**old, "config": get_preset("explore-eqa").to_dict()}
    diff, _ = rundir.resume_difference(old, now, complete_config)
    assert "--set agent.explore_eqa.view_roles=" in diff and "question_relevance" in diff
    at_old = get_preset("explore-eqa").with_overrides({"agent.explore_eqa.view_roles": every})
    assert rundir.resume_difference(old, {**old, "config": at_old.to_dict()}, complete_config)[0] is None
    # the oracle roles follow: all three per-view roles again
    assert {"room_classifier", "target_relevance"} <= set(at_old.oracle_roles)


def test_a_fast_eqa_run_without_explore_eqas_fields_resumes():
    """Only explore-eqa reads ``values`` and ``view_roles``: a run of another policy made before
    they existed resumes at today's defaults."""
    from fasteqa import rundir
    from fasteqa.agent.registry import get_preset
    from fasteqa.runner.evaluation import complete_config

    for preset in ("fast-eqa", "fine-eqa"):
        saved = get_preset(preset).to_dict()
        for name in ("values", "prompt_points", "view_roles"):
            del saved["agent"]["explore_eqa"][name]
        old = {"benchmark": "b", "simulator": "procedural", "config": saved}
        now = {**old, "config": get_preset(preset).to_dict()}
        assert rundir.resume_difference(old, now, complete_config)[0] is None, preset


def test_explore_eqa_calls_per_step(sim, small_config):
    """Explore-EQA's 4 single-token scorings on a scored view (peers.md): question relevance (the
    memory's score, the loop's only per-view role), the stop decider's confidence, one chooser
    call (LSV) and one more question-relevance call (GSV); a view without prompt points makes
    the first two only. No room classifier, no target relevance."""
    from collections import Counter

    small_points = {"agent.explore_eqa.prompt_points.circle_radius_px": 6}
    config = small_config.with_overrides({"policy": "explore-eqa", "agent.max_steps": 12, **small_points})
    perception = build_perception(config.perception)
    perception.bind_scene(sim.metadata)
    result = build_agent(config, perception).run(sim, question_about(sim, "toilet", qid="pp-calls").task())
    scored = 0
    for s in result.steps[1:-1]:  # the first view is never stop-checked; the last carries the answer
        c = Counter(s.model_calls)
        if s.step_type == "obstruction":  # turned away before the policy decided: no stop check
            continue
        assert set(c) <= {"stop", "chooser", "question_relevance"}, s.model_calls
        assert c["stop"] == 1 and c["chooser"] in (0, 1), s.model_calls
        assert c["question_relevance"] == 1 + c["chooser"], s.model_calls
        assert sum(c.values()) in (2, 4), s.model_calls
        scored += c["chooser"]
    assert scored >= 1
    assert result.memory and all(item.score == item.vqa_score for item in result.memory)


def test_explore_eqa_view_roles_are_its_config(sim, small_config):
    """``agent.explore_eqa.view_roles`` names the per-view roles (all three: the memory scored as
    fast-eqa's, what the baseline did before the field existed); a bad name is refused."""
    from collections import Counter

    every = ["room_classifier", "target_relevance", "question_relevance"]
    config = small_config.with_overrides(
        {"policy": "explore-eqa", "agent.max_steps": 4, "agent.explore_eqa.view_roles": every}
    )
    perception = build_perception(config.perception)
    perception.bind_scene(sim.metadata)
    result = build_agent(config, perception).run(sim, question_about(sim, "toilet", qid="pp-roles").task())
    assert all(Counter(s.model_calls)["room_classifier"] == 1 for s in result.steps[:-1])
    with pytest.raises(ConfigError, match="view_roles must name roles of"):
        small_config.with_overrides({"agent.explore_eqa.view_roles": ["detector"]})
    with pytest.raises(ConfigError, match="view_roles must include question_relevance"):
        small_config.with_overrides(
            {"agent.explore_eqa.values": "projection", "agent.explore_eqa.view_roles": ["room_classifier"]}
        )
