"""``fasteqa ablate``: every cell of the suite's table filled with its std, finished presets skipped
on a rerun, a run killed with SIGKILL resumed without redoing finished presets; suites and the
paper's numbers."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from tables_cli import CHEAP, generate

from fasteqa import rundir
from fasteqa.agent.registry import get_preset
from fasteqa.cli import main
from fasteqa.errors import ConfigError, DataFormatError
from fasteqa.tables.paper import paper_numbers, parse_paper_numbers
from fasteqa.tables.suites import get_suites, register_suite, suite_names, unregister_suite

HERE = Path(__file__).parent
TABLE3 = ["no-doorways", "no-clip", "no-vlm", "no-cot", "fast-eqa"]


def _table_rows(md: str, title: str) -> list[list[str]]:
    section = md.split(f"## {title}")[1].split("## ")[0]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    return [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]


@pytest.mark.slow
def test_table3_fills_every_cell_with_std_and_skips_finished_presets(runs, tmp_path, capsys):
    out = tmp_path / "ablate"
    lines = runs["bench"].read_text().splitlines(keepends=True)
    bench = tmp_path / "mc.jsonl"  # the multiple-choice questions: every figure applies
    bench.write_text("".join(line for line in lines if json.loads(line)["choices"]))
    argv = ["ablate", "--benchmark", str(bench), "--out", str(out), "--suite", "table3"]
    argv += ["--trials", "2", "--limit", "1", "--no-record", "--quiet", *CHEAP]
    assert main(argv) == 0
    assert "tables: " in capsys.readouterr().out
    md = (out / "table.md").read_text()
    rows = _table_rows(md, "Table 3: ablations of FAST-EQA's components")
    assert [r[1] for r in rows] == TABLE3
    assert [r[0] for r in rows] == ["w/o doorways", "w/o CLIP", "w/o VLM", "w/o CoT", "full"]
    for r, preset in zip(rows, TABLE3, strict=True):
        summary = json.loads((out / preset / rundir.SUMMARY_JSON).read_text())
        std = summary["trials"]["std"]
        assert summary["trials"]["n"] == 2 and summary["n_episodes"] == 2
        assert r[2] == f"{summary[summary['trials']['metric']]:.1f} ± {std:.1f}", r
        assert r[3] == "2" and r[4] == "2" and "—" not in (*r[2:6], r[7])
        first = summary["first_evidence_step"]  # "—" when no episode saw its evidence
        assert r[6] == ("—" if first is None else f"{first:.1f}")
        assert r[8] == f"{paper_numbers().value('table3', preset):g}"
    assert "ORACLE: in 5 of 5 runs" in md
    assert "| SR ± std (this run) |" in md
    html = (out / "table.html").read_text()
    assert (
        "id='table-table3'" in html and "id='chart-table3-ours'" in html and "id='chart-table3-paper'" in html
    )
    before = {p: (out / p / rundir.RESULTS_JSONL).stat().st_mtime_ns for p in TABLE3}
    # The same command again: every preset is done and skipped, nothing is rewritten.
    assert main([a for a in argv if a != "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("skipped") == 5
    assert {p: (out / p / rundir.RESULTS_JSONL).stat().st_mtime_ns for p in TABLE3} == before


def _ablate(bench: Path, out: Path) -> subprocess.Popen:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(HERE), *sys.path]),
        "FASTEQA_PLUGINS": "tables_plugin",
        "OPENBLAS_NUM_THREADS": "1",
    }
    cmd = [sys.executable, "-m", "fasteqa.cli", "ablate", "--benchmark", str(bench), "--out", str(out)]
    cmd += ["--suite", "tiny", "--trials", "1", "--no-record", *CHEAP]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _n_rows(path: Path) -> int:
    return len(rundir.read_results(path)) if path.exists() else 0


@pytest.mark.slow
def test_kill9_resumes_without_redoing_finished_presets(tmp_path):
    bench = generate(tmp_path / "b.jsonl", per_house=3, seed=1)
    out = tmp_path / "ablate"
    p = _ablate(bench, out)
    second = out / "no-cot" / rundir.RESULTS_JSONL
    deadline = time.monotonic() + 240
    while _n_rows(second) < 1 and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert p.poll() is None, p.communicate()  # killed in the middle of the second preset
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    first = out / "fast-eqa" / rundir.RESULTS_JSONL
    assert _n_rows(first) == 3 and 1 <= _n_rows(second) < 3
    done_bytes, done_mtime = first.read_bytes(), first.stat().st_mtime_ns
    n_before = _n_rows(second)

    final = _ablate(bench, out)
    stdout, stderr = final.communicate(timeout=240)
    assert final.returncode == 0, stderr
    assert re.search(r"\[1/2\] fast-eqa: done \(3 episodes .*\), skipped", stderr), stderr
    assert (
        f"[2/2] no-cot: {3 - n_before} episodes" in stderr and f"resuming ({n_before} already done)" in stderr
    )
    assert first.read_bytes() == done_bytes and first.stat().st_mtime_ns == done_mtime
    keys = [rundir.row_key(r) for r in rundir.read_results(second)]
    assert len(keys) == len(set(keys)) == 3
    assert "not run" not in (out / "table.md").read_text() and "| w/o CoT | no-cot |" in stdout


def test_suites_registry_and_presets():
    assert suite_names()[:3] == ("table3", "k", "lambda") and suite_names()[-1] == "all"
    assert [r.preset for r in get_suites("k")[0].rows] == [f"k{k}" for k in range(1, 7)]
    assert [r.preset for r in get_suites("lambda")[0].rows] == [
        "no-clip",
        "lam0.5",
        "lam0.6",
        "fast-eqa",
        "no-vlm",
    ]
    budget = get_suites("budget")[0].rows
    configs = [get_preset(r.preset) for r in budget]
    assert [(c.policy, c.agent.budget_factor) for c in configs] == [
        ("fast-eqa", 1.5), ("fbe", 1.5), ("fast-eqa", 2.0), ("fbe", 2.0), ("fast-eqa", 3.0), ("fbe", 3.0)
    ]
    assert [r.preset for r in budget][-2:] == ["fast-eqa", "fbe"]  # the reference budget: the plain presets
    with pytest.raises(ConfigError, match="unknown suite 'nope'; valid: table3, k, lambda"):
        get_suites("nope")
    register_suite("extra", "An extra suite", [("full", "fast-eqa")])
    try:
        assert "extra" in suite_names() and get_suites("all")[-1].name == "extra"
        with pytest.raises(ConfigError, match="already registered"):
            register_suite("extra", "again", [("full", "fast-eqa")])
    finally:
        unregister_suite("extra")
    with pytest.raises(ConfigError, match="reserved"):
        register_suite("all", "x", [("full", "fast-eqa")])


def test_presets_with_one_config_run_once(tmp_path):
    from fasteqa.agent.registry import get_preset
    from fasteqa.tables.ablate import plan_presets

    runs = plan_presets(
        tmp_path, ["fast-eqa", "k3", "k5"], {p: get_preset(p) for p in ("fast-eqa", "k3", "k5")}
    )
    assert [(r.preset, r.same_as, r.out_dir.name) for r in runs] == [
        ("fast-eqa", None, "fast-eqa"),
        ("k3", "fast-eqa", "fast-eqa"),
        ("k5", None, "k5"),
    ]


def test_paper_numbers():
    paper = paper_numbers()
    assert paper.value("table3", "fast-eqa") == 76 and paper.value("k", "k5") == 80
    assert paper.value("lambda", "lam0.5") is None  # not published here: printed as a dash
    with pytest.raises(DataFormatError, match="suites.k.k1 must be a number or null"):
        parse_paper_numbers({"suites": {"k": {"k1": "69"}}})
