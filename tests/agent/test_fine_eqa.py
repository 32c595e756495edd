"""Fine-EQA: the region grid, the four-state goal machine, and the model calls per step."""

from collections import Counter

import numpy as np
import pytest
from agent_helpers import question_about

from fasteqa.agent import build_agent
from fasteqa.agent.peers.fine_eqa import GOE_POINT, GOE_TURN, FineEQAPolicy
from fasteqa.agent.peers.fine_eqa_config import FINE_EQA_REGIONS, FineEQAConfig
from fasteqa.agent.peers.regions import GOEMachine, GOEState, RegionGrid
from fasteqa.agent.registry import get_preset
from fasteqa.errors import ConfigError
from fasteqa.perception.factory import build_perception
from fasteqa.sim.procedural import ProceduralSimulator


def first(region, left):
    return left[0] if left else None


def test_each_goal_point_is_followed_by_its_turns_then_frontiers_again():
    m = GOEMachine(n_regions=2, points_per_region=2, turn_steps=3)
    assert m.step(first).state == GOEState.FRONTIER  # no candidate yet
    for xy in ((1.0, 0.0), (3.0, 0.0), (5.0, 0.0)):
        assert m.offer(0, xy)
    d = m.step(first)
    assert (d.state, d.goal_xy, d.region) == (GOEState.POINT, (1.0, 0.0), 0)
    assert m.step(first).goal_xy == (1.0, 0.0)  # walked to until reached
    m.reached()
    assert [m.step(first).state for _ in range(3)] == [GOEState.TURN] * 3
    # The turns used no candidate up (Fine-EQA's code pops one on every GOE step).
    assert m.candidates[0] == [(3.0, 0.0), (5.0, 0.0)]
    assert m.step(first).goal_xy == (3.0, 0.0)
    m.reached()
    assert [m.step(first).state for _ in range(3)] == [GOEState.TURN] * 3
    assert m.step(first).state == GOEState.FRONTIER  # 2 points per region: back to frontiers
    assert 0 in m.done and not m.offer(0, (9.0, 0.0))
    # The next target region with a candidate comes next.
    assert m.offer(1, (7.0, 0.0))
    d = m.step(first)
    assert (d.state, d.region, d.goal_xy) == (GOEState.POINT, 1, (7.0, 0.0))


def test_candidates_near_a_visited_point_are_not_offered_and_unreachable_goals_are_skipped():
    m = GOEMachine(n_regions=1, points_per_region=3, turn_steps=0, visited_radius_m=0.5)
    m.offer(0, (1.0, 1.0))
    m.offer(0, (4.0, 1.0))
    assert m.step(first).goal_xy == (1.0, 1.0)
    m.unreachable()
    assert not m.offer(0, (1.2, 1.0))  # within 0.5 m of the point given up
    assert m.step(first).goal_xy == (4.0, 1.0)
    m.reached()
    # No candidate left and pick finds no cell of the patch: the region is done.
    assert m.step(first).state == GOEState.FRONTIER and m.done == {0}


def test_region_grid_marks_discs_and_joins_points_of_one_region():
    g = RegionGrid(disc_m=1.0, join_m=3.0)
    g.align((0.0, 0.0), (100, 40), 0.1)
    g.place((1.5, 2.0), 3)
    g.place((4.0, 2.0), 3)  # 2.5 m away: joined
    g.place((8.0, 2.0), 5)  # another region: its own disc
    mask = g.mask(3)
    assert mask[g.cell((1.5, 2.9))] and not mask[g.cell((1.5, 3.2))]
    assert mask[g.cell((2.75, 2.0))] and mask[g.cell((2.75, 2.8))]  # along the join
    assert g.mask(5)[g.cell((8.0, 2.0))] and not g.mask(3)[g.cell((8.0, 2.0))]
    g.place((9.9, 2.0), 3)  # 5.9 m from the nearest region-3 point: not joined
    assert not mask[g.cell((6.0, 2.0))] and not g.mask(3)[g.cell((6.0, 2.0))]
    before = g.mask(3).sum()
    g.align((-1.0, 0.0), (110, 40), 0.1)  # the map grows toward -x
    assert g.mask(3).sum() == before and g.mask(3)[g.cell((1.5, 2.0))]


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="unknown agent.fine_eqa.region_point 'vlm'"):
        FineEQAConfig(region_point="vlm")
    with pytest.raises(ConfigError, match="points_per_region must be an int >= 1, got 0"):
        FineEQAConfig(points_per_region=0)


def test_preset_sets_the_camera_the_regions_and_the_policy():
    config = get_preset("fine-eqa")
    assert config.policy == "fine-eqa"
    c = config.camera
    assert (c.width, c.height, c.hfov_deg, c.tilt_deg) == (512, 512, 90.0, 0.0)
    assert tuple(config.perception.room_vocabulary) == FINE_EQA_REGIONS and len(FINE_EQA_REGIONS) == 20


@pytest.fixture(scope="module")
def sim():
    from fasteqa.config import CameraConfig

    s = ProceduralSimulator(5, assets="primitive", camera=CameraConfig(160, 160, 90.0, tilt_deg=0.0))
    yield s
    s.close()


def test_one_stop_question_and_at_most_four_scorings_per_step(sim):
    config = get_preset("fine-eqa").with_overrides(
        {"camera.width": 160, "camera.height": 160, "agent.max_steps": 25,
         "agent.fine_eqa.prompt_points.circle_radius_px": 6,
         # views with one point are scored too, so that this short episode has scored steps (the
         # calls of a scored step do not depend on how many points it has)
         "agent.fine_eqa.prompt_points.min_points": 1}
    )  # fmt: skip
    perception = build_perception(config.perception)
    perception.bind_scene(sim.metadata)
    agent = build_agent(config, perception)
    assert isinstance(agent.policy, FineEQAPolicy) and agent.policy.senses is False
    result = agent.run(sim, question_about(sim, "toilet", qid="fe-calls").task())
    scorings = ("chooser", "question_relevance", "room_classifier", "room_heatmap")
    decided = [s for s in result.steps if s.action != "done"]
    scored = 0
    for s in decided[1:-1]:  # the first step is never stop-checked; the last carries the answer
        calls = Counter(s.model_calls)
        assert calls["stop"] == 1, s.model_calls
        assert set(calls) <= {"stop", *scorings}, s.model_calls  # no per-view roles, no memory
        n = sum(calls[r] for r in scorings)
        assert n in (0, 4), s.model_calls  # all four on a view with prompt points, else none
        scored += n == 4
        if n == 4:
            assert all(calls[r] == 1 for r in scorings)
    assert scored >= 1
    assert sum(Counter(s.model_calls)["answer"] for s in result.steps) == 1
    types = {s.step_type for s in result.steps}
    assert types & {"frontier", GOE_POINT, GOE_TURN}
    if result.stop_reason == "budget":
        assert result.answer_source == "blind"
    else:
        assert result.stop_reason == "policy" and result.answer_source == "policy"
    assert np.isfinite(result.path_length_m)


def test_preset_runs_end_to_end_from_the_command_line(tmp_path):
    from fasteqa import rundir
    from fasteqa.cli import main

    bench, out = tmp_path / "b.jsonl", tmp_path / "run"
    gen = ["bench", "generate", "--houses", "1", "--seed", "0", "--per-house", "2", "--out", str(bench), "-q"]
    assert main(gen) == 0
    cheap = ["--set", "camera.width=128", "--set", "camera.height=128", "--set", "agent.max_steps=4"]
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--preset", "fine-eqa", "--quiet"]
    assert main([*argv, "--no-record", *cheap]) == 0
    rows = rundir.read_results(out / "results.jsonl")
    assert len(rows) == 2 and [r["error"] for r in rows] == [None, None]
    for r in rows:  # one view per step, the answer from the stop view or blind
        assert r["views"] == r["frames"] and r["steps"] <= r["views"] <= r["steps"] + 1
        assert r["answer_source"] == ("blind" if r["stop_reason"] == "budget" else "policy")
        assert "room_classifier" not in r["model_calls"] or r["model_calls"].get("chooser", 0) >= 1
    saved = (out / "config.json").read_text()
    assert '"policy": "fine-eqa"' in saved and '"fine_eqa"' in saved and '"cloakroom"' in saved
