"""Metrics on hand-computed cases (docs/formats.md §4)."""

from __future__ import annotations

import math

import pytest

from fasteqa.bench import metrics as m
from fasteqa.errors import ConfigError


def test_success_rate_and_steps():
    assert m.success_rate([True, False, True, True]) == 75.0
    assert m.success_rate([]) is None
    # q / sqrt(S * 9): 30 / sqrt(100*9) = 1.0, 15 / sqrt(25*9) = 1.0, 6 / sqrt(4*9) = 1.0 -> mean 1.0
    assert m.normalized_steps_paper([30, 15, 6], [100.0, 25.0, 4.0]) == pytest.approx(1.0)
    # gamma 4: 10/sqrt(100*4) = 0.5, 20/sqrt(25*4) = 2.0 -> 1.25
    assert m.normalized_steps_paper([10, 20], [100.0, 25.0], gamma_s=4.0) == pytest.approx(1.25)
    # reference: successful only: 10/20, 30/40 -> 0.625 (the failed 5/10 is ignored)
    assert m.normalized_steps_reference([10, 5, 30], [20, 10, 40], [True, False, True]) == pytest.approx(
        0.625
    )
    assert m.normalized_steps_reference([10], [20], [False]) is None


def test_llm_metrics():
    # sigma 5, 3, unanswered(1): score (100 + 60 + 20)/3 = 60; match (100 + 50 + 0)/3 = 50
    assert m.llm_score([5, 3, None]) == pytest.approx(60.0)
    assert m.llm_match([5, 3, None]) == pytest.approx(50.0)
    assert m.llm_match([1, 1]) == 0.0 and m.llm_score([1]) == 20.0


def test_e_path():
    # delta 1 (sigma 5, OpenEQA), l=4, p=8 -> 50; delta 0.5 (sigma 3), l=6, p=3 -> 50; mean 50
    d = [m.delta_open_eqa(5), m.delta_open_eqa(3)]
    assert m.e_path(d, [4.0, 6.0], [8.0, 3.0]) == pytest.approx(50.0)
    # EXPRESS delta sigma/5: sigma 4 -> 0.8, l=5, p=10 -> 40
    assert m.e_path([m.delta_express(4)], [5.0], [10.0]) == pytest.approx(40.0)
    assert m.e_path([1.0], [0.0], [0.0]) == 100.0


def test_trials_stats():
    s = m.trials_stats([60.0, 70.0, 80.0])
    assert s["n"] == 3 and s["mean"] == pytest.approx(70.0) and s["std"] == pytest.approx(math.sqrt(200 / 3))
    assert m.trials_stats([55.0]) == {"n": 1, "mean": 55.0, "std": 0.0}


def _mc_row(qid, trial, correct, cat="count", steps=10, max_steps=20, area=100.0, **kw):
    return {
        "question_id": qid,
        "trial": trial,
        "choices": ["a", "b", "c", "d"],
        "answer": "A",
        "prediction": "A" if correct else "B",
        "correct": correct,
        "category": cat,
        "steps": steps,
        "max_steps": max_steps,
        "navigable_area_m2": area,
        "path_length_m": 8.0,
        "gt_path_length_m": 4.0,
        "step_time_s": {"total": 2.0 * steps, "render": 0.5 * steps, "mapping": 0.1 * steps},
        "model_calls": {"reasoner": 2},
        "tokens": 100,
        "error": None,
        **kw,
    }


def test_summarize_multiple_choice_with_trials():
    rows = [
        _mc_row("q1", 0, True),
        _mc_row("q2", 0, False, cat="location"),
        _mc_row("q1", 1, True),
        _mc_row("q2", 1, True, cat="location"),
        _mc_row("q3", 0, False, error="boom", steps=0),
        _mc_row("q3", 1, True),
    ]
    s = m.summarize(rows, "hm-eqa")
    assert s["n_episodes"] == 6 and s["n_errors"] == 1
    # trial 0: 1/3 correct, trial 1: 3/3 -> mean (33.33 + 100)/2
    assert s["success_rate"] == pytest.approx((100 / 3 + 100) / 2)
    assert s["trials"]["n"] == 2 and s["trials"]["std"] == pytest.approx((100 - 100 / 3) / 2)
    assert s["trials"]["metric"] == "success_rate"
    assert s["llm_match"] is None and s["llm_score"] is None and s["e_path"] is None
    # paper: steps 10,10,10,10,0,10 over sqrt(100*9)=30 -> mean (50/30)/6
    assert s["normalized_steps"] == pytest.approx(50 / 30 / 6)
    assert s["normalized_steps_reference"] == pytest.approx(0.5)  # 10/20 on the 4 successes
    # 50 steps in total; 2 s/step; render 0.5 s/step
    assert s["mean_step_time_s"] == pytest.approx(2.0) and s["step_time_breakdown_s"][
        "render"
    ] == pytest.approx(0.5)
    assert s["step_time_breakdown_s"]["planning"] == 0.0
    assert s["by_category"]["location"] == {"n": 2, "success_rate": 50.0}
    assert s["by_category"]["count"]["n"] == 4
    assert s["model_calls"] == {"reasoner": 12} and s["tokens"] == 600


def test_summarize_step_time_per_loop_iteration_and_budget_area():
    # Two episodes: 4 and 6 loop iterations (spin views included) taking 2 s and 4 s; their
    # step_time_s totals also hold parsing and answering (8 s and 10 s).
    rows = [
        _mc_row("q1", 0, True, steps=3, frames=4, loop_time_s=2.0, budget_area_m2=400.0),
        _mc_row("q2", 0, True, steps=5, frames=6, loop_time_s=4.0, budget_area_m2=100.0),
    ]
    rows[0]["step_time_s"] = {"total": 8.0, "reasoning": 6.0}
    rows[1]["step_time_s"] = {"total": 10.0, "reasoning": 6.0}
    s = m.summarize(rows, "hm-eqa")
    assert s["step_time_s"] == pytest.approx(6.0 / 10)  # per iteration, parse and answer left out
    assert s["mean_step_time_s"] == pytest.approx(18.0 / 8)  # the full breakdown over counted steps
    # The budget area (not the navigable 100 m²) normalises: 3/sqrt(400*9) and 5/sqrt(100*9).
    assert s["normalized_steps"] == pytest.approx((3 / 60 + 5 / 30) / 2)
    old = [{k: v for k, v in r.items() if k not in ("loop_time_s", "budget_area_m2")} for r in rows]
    s_old = m.summarize(old, "hm-eqa")  # rows from before: no per-iteration time, navigable area
    assert s_old["step_time_s"] is None
    assert s_old["normalized_steps"] == pytest.approx((3 / 30 + 5 / 30) / 2)


def test_summarize_evidence_seen_and_first_evidence_step():
    rows = [_mc_row(f"q{i}", 0, True) for i in range(4)]
    for r, evidence, first in zip(rows, ([3], [4, 5], [6], []), (2, None, 7, None), strict=True):
        r["evidence"], r["first_evidence_step"] = evidence, first
    s = m.summarize(rows, "hm-eqa")
    assert s["evidence_seen"] == pytest.approx(2 / 3)  # the row without evidence does not count
    assert s["first_evidence_step"] == pytest.approx(4.5)  # over the two that saw it
    for r in rows:
        r["evidence"] = []
    s = m.summarize(rows, "hm-eqa")
    assert s["evidence_seen"] is None and s["first_evidence_step"] is None


def _open_row(qid, sigma, pred="a chair", label=None, l=4.0, p=8.0, trial=0):
    return {
        "question_id": qid,
        "trial": trial,
        "choices": None,
        "answer": "a chair",
        "prediction": pred,
        "llm_score": sigma,
        "category": "identification",
        "label": label,
        "steps": 5,
        "path_length_m": p,
        "gt_path_length_m": l,
        "error": None,
    }


def test_summarize_open_eqa_and_express():
    rows = [
        _open_row("a", 5, label="object recognition"),
        _open_row("b", 3, label="world knowledge", l=6.0, p=3.0),
        _open_row("c", None, pred="", label="world knowledge"),
    ]
    s = m.summarize(rows, "open-eqa")
    assert s["llm_match"] == pytest.approx(50.0) and s["success_rate"] is None and s["llm_score"] is None
    # deltas 1, .5, 0; ratios .5, 1, .5 -> (50 + 50 + 0)/3
    assert s["e_path"] == pytest.approx(100 / 3)
    assert s["by_category"] == {
        "object recognition": {"n": 1, "llm_match": 100.0},
        "world knowledge": {"n": 2, "llm_match": 25.0},
    }
    assert s["normalized_steps"] is None
    e = m.summarize(rows, "express")
    assert e["llm_score"] == pytest.approx(60.0) and e["llm_match"] is None
    # deltas .8*... : 1*.5, .6*1, .2*.5 -> (50 + 60 + 10)/3
    assert e["e_path"] == pytest.approx(40.0)
    # an answered but not yet judged row: the open metrics are unknown, not guessed
    # an episode that crashed counts with delta = 0 in E_path and sigma = 1 in LLM-Match
    crashed = dict(_open_row("x", 1, pred=None), error="boom", path_length_m=None)
    s2 = m.summarize([*rows, crashed], "open-eqa")
    assert s2["e_path"] == pytest.approx(100 / 4) and s2["llm_match"] == pytest.approx(150 / 4)
    assert s2["n_errors"] == 1
    unjudged = m.summarize([*rows, _open_row("d", None)], "open-eqa")
    assert unjudged["llm_match"] is None and unjudged["e_path"] is None


def test_summarize_procedural_mixed_and_bad_kind():
    rows = [_mc_row("q1", 0, True), _mc_row("q2", 0, False), _open_row("o1", 5), _open_row("o2", 1)]
    s = m.summarize(rows, "procedural")
    assert s["success_rate"] == 50.0 and s["llm_match"] == 50.0
    # e_path deltas 1, 0 (mc), 1, 0 (open); ratios all .5 -> (50 + 0 + 50 + 0)/4
    assert s["e_path"] == pytest.approx(25.0)
    assert s["by_category"]["identification"] == {"n": 2, "llm_match": 50.0}
    with pytest.raises(ConfigError, match="unknown benchmark kind 'hmeqa'"):
        m.summarize(rows, "hmeqa")
    assert m.summarize([], "hm-eqa")["success_rate"] is None
