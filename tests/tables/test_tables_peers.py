"""``fasteqa ablate --suite peers``: the six methods in a Table 1 and a Table 2 analog, every cell
filled on a tiny benchmark; the per-step costs on hand-computed rows."""

from __future__ import annotations

import json

import pytest
from tables_cli import CHEAP, generate

from fasteqa import rundir
from fasteqa.cli import main
from fasteqa.errors import ConfigError
from fasteqa.tables.peers import NO_STEP, PAPER_STEP_TIME_S, STEP_DEFINITIONS, per_step_costs
from fasteqa.tables.suites import get_suites, register_suite

METHODS = ["fast-eqa", "fbe", "explore-eqa", "fine-eqa", "3d-mem", "blind"]
TITLE = "The methods of the paper's Table 1 on the shared stack"


def _rows(md: str, title: str) -> list[list[str]]:
    section = md.split(f"## {title}")[1].split("## ")[0]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    return [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]


def test_the_suite_lists_the_six_methods_with_their_step():
    suite = get_suites("peers")[0]
    assert [r.preset for r in suite.rows] == METHODS and suite.layout == "peers"
    assert set(STEP_DEFINITIONS) == set(METHODS)
    with pytest.raises(ConfigError, match="unknown layout 'wide'; valid: ablation, peers"):
        register_suite("wide-one", "x", [("full", "fast-eqa")], layout="wide")


@pytest.mark.slow  # six methods' episodes (about 14 s): the whole suite runs it, --fast does not
def test_peers_fills_both_tables_on_a_tiny_benchmark(tmp_path, capsys):
    bench = generate(tmp_path / "b.jsonl")  # multiple choice and open questions
    out = tmp_path / "peers"
    argv = ["ablate", "--benchmark", str(bench), "--out", str(out), "--suite", "peers"]
    assert main([*argv, "--trials", "1", "--limit", "2", "--no-record", "--quiet", *CHEAP]) == 0
    md = (out / "table.md").read_text()
    t1, t2 = _rows(md, f"{TITLE}: Table 1 analog"), _rows(md, f"{TITLE}: Table 2 analog (per step)")
    assert [r[0] for r in t1] == METHODS and [r[0] for r in t2] == METHODS
    for r in (*t1, *t2):
        assert "not run" not in r and all(c for c in r), r
    for r, preset in zip(t1, METHODS, strict=True):
        summary = json.loads((out / preset / rundir.SUMMARY_JSON).read_text())
        assert r[1] == STEP_DEFINITIONS[preset] and r[3] == "2" and r[4] == "0"
        assert r[2].startswith(f"{summary['success_rate']:.1f} ± ")
        assert r[8] == f"{summary['normalized_views']:.3f}" and r[11] == f"{summary['e_path']:.1f}"
    blind = t2[-1]
    assert blind[1:6] == [NO_STEP] * 5
    for r, preset in zip(t2[:-1], METHODS[:-1], strict=True):
        rows = rundir.load_rows(out / preset)
        costs = per_step_costs(rows)
        assert r[1] == f"{costs['calls']:.2f}" and r[2] == f"{costs['images']:.2f}", r
        assert r[3] == "0"  # no language model served a call
        assert r[6] == (f"{PAPER_STEP_TIME_S[preset]:.2f}" if preset in PAPER_STEP_TIME_S else "—")
    # 3D-Mem's step: its three views and the detector on each; its rows say how many views
    mem = rundir.load_rows(out / "3d-mem")
    assert all(r["views"] >= 3 * r["steps"] for r in mem)
    assert all(r["model_images"].get("detector", 0) == r["model_calls"]["detector"] for r in mem)
    assert "table-peers" in (out / "table.html").read_text()


def test_per_step_costs_on_hand_computed_rows():
    rows = [
        {"steps": 2, "model_calls": {"parser": 1, "stop": 2, "chooser": 2, "answer": 1},
         "model_images": {"stop": 5, "chooser": 2, "answer": 3}, "tokens": {"prompt": 100},
         "step_time_s": {"mapping": 0.2, "planning": 0.1, "render": 0.4, "perception": 9.0}},
        {"steps": 2, "model_calls": {"stop": 2}, "model_images": {"stop": 2}, "tokens": {"prompt": 60},
         "step_time_s": {"mapping": 0.2, "planning": 0.3, "render": 0.4, "reasoning": 5.0}},
        {"steps": 9, "error": "boom", "model_calls": {"stop": 9}},  # left out
    ]  # fmt: skip
    c = per_step_costs(rows)
    assert c["calls"] == pytest.approx(6 / 4) and c["images"] == pytest.approx(9 / 4)
    assert c["prompt_tokens"] == pytest.approx(40.0)
    assert c["agent_s"] == pytest.approx(0.8 / 4) and c["render_s"] == pytest.approx(0.8 / 4)
    assert per_step_costs([{"steps": 0, "model_calls": {"answer": 1}}])["calls"] is None
