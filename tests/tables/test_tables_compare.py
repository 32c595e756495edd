"""``fasteqa compare``: SR values equal each summary.json, oracle runs are marked, LaTeX is
compile-ready (compiled when a TeX engine is installed), the HTML page opens in headless Chromium
with its charts."""

from __future__ import annotations

import csv
import io
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from fasteqa import rundir
from fasteqa.cli import main
from fasteqa.tables.compare import latex_escape, render
from fasteqa.tables.runs import load_run, preset_of


@pytest.fixture(scope="module")
def three(runs, tmp_path_factory) -> list[Path]:
    """The unsharded run, shard 0, and a copy of shard 1 whose summary says no oracle role."""
    clean = tmp_path_factory.mktemp("clean") / "clean"
    shutil.copytree(runs["s1"], clean, ignore=shutil.ignore_patterns("episodes"))
    summary = json.loads((clean / rundir.SUMMARY_JSON).read_text())
    summary.update(oracle_roles=[], success_rate=12.5, trials={**summary["trials"], "std": 2.25})
    (clean / rundir.SUMMARY_JSON).write_text(json.dumps(summary))
    return [runs["full"], runs["s0"], clean]


def _summaries(dirs):
    return [json.loads((d / rundir.SUMMARY_JSON).read_text()) for d in dirs]


def _md_rows(text: str) -> list[list[str]]:
    lines = [line for line in text.splitlines() if line.startswith("|")]
    return [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]


@pytest.mark.slow
def test_markdown_and_csv_values_equal_the_summaries(three, capsys):
    assert main(["compare", *map(str, three), "--categories"]) == 0
    text = capsys.readouterr().out
    header = [c.strip() for c in text.splitlines()[0].strip("|").split("|")]
    rows = _md_rows(text)
    assert len(rows) == 3
    sr, oracle = header.index("SR ± std"), header.index("oracle")
    for row, s in zip(rows, _summaries(three), strict=True):
        assert row[sr] == f"{s['success_rate']:.1f} ± {s['trials']['std']:.1f}"
        assert row[header.index("n")] == str(s["n_episodes"])
        for cat, entry in s["by_category"].items():
            value = entry.get("success_rate", entry.get("llm_match"))
            assert row[header.index(cat)] == f"{value:.1f}"
    assert [r[oracle] for r in rows] == ["ORACLE", "ORACLE", "no"]
    assert "ORACLE: in 2 of 3 runs ground truth" in text
    assert rows[2][sr] == "12.5 ± 2.2"  # the (edited) summary's own value, not recomputed

    assert main(["compare", *map(str, three), "--format", "csv", "--labels", "a,b,c"]) == 0
    records = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    for rec, s in zip(records, _summaries(three), strict=True):
        assert float(rec["score"]) == s["success_rate"] and float(rec["std"]) == s["trials"]["std"]
        assert float(rec["normalized_steps"]) == s["normalized_steps"]
        assert rec["metric"] == "success_rate"
    assert [r["run"] for r in records] == ["a", "b", "c"]


def test_preset_is_recognised_from_the_resolved_config():
    from fasteqa.agent.registry import get_preset

    assert preset_of(get_preset("fbe").to_dict()) == "fbe"
    assert preset_of(get_preset("k5").with_overrides({"camera.width": 160}).to_dict()) == "k5+"
    assert preset_of(get_preset("fast-eqa").with_overrides({"camera.width": 160}).to_dict()) == "fast-eqa+"
    assert preset_of(get_preset("lam0.5").to_dict()) == "lam0.5"
    # A run recorded before a config field existed still reads as its preset.
    older = get_preset("fbe").to_dict()
    del older["perception"]["prompt_set"]
    assert preset_of(older) == "fbe"


def _latex_engine() -> str | None:
    for name in ("pdflatex", "lualatex", "xelatex", "tectonic"):
        if shutil.which(name):
            return name
    return None


def test_latex_is_compile_ready(three, tmp_path):
    runs = [
        load_run(d, label) for d, label in zip(three, ["50% run_1", "a & b #2", "x~y {z} $"], strict=True)
    ]
    text = render(runs, "latex", title="Results: 100% of R&D_#1")
    assert text.isascii()
    assert text.count("\\begin{") == text.count("\\end{") == 2
    body = re.sub(r"\\[{}%&#$_]", "", text)  # escaped specials
    assert body.count("{") == body.count("}")
    # No unescaped special character outside the markup we emit.
    for ch in "%&#_$":
        for line in text.splitlines():
            stripped = re.sub(r"\\" + re.escape(ch), "", line).replace("$\\pm$", "")
            if ch == "&":
                stripped = stripped.replace(" & ", " ")
            assert ch not in stripped, (ch, line)
    spec = re.search(r"\\begin\{tabular\}\{([lr]+)\}", text).group(1)
    rows = [line for line in text.splitlines() if line.endswith("\\\\")]
    assert len(rows) == 4 and all(r.count(" & ") == len(spec) - 1 for r in rows)
    assert "50\\% run\\_1" in text and "a \\& b \\#2" in text and "\\textasciitilde{}" in text
    assert latex_escape("λ = 0.7 — ±") == "$\\lambda$ = 0.7 --- $\\pm$"
    engine = _latex_engine()
    if engine is None:
        return  # structure checked; no TeX engine installed here to compile it
    doc = tmp_path / "t.tex"
    doc.write_text("\\documentclass{article}\n\\begin{document}\n" + text + "\\end{document}\n")
    out = subprocess.run(
        [engine, "-interaction=nonstopmode", doc.name], cwd=tmp_path, capture_output=True, timeout=120
    )
    assert out.returncode == 0, out.stdout[-2000:]


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed")
def test_html_page_opens_in_headless_chromium_with_charts(three, tmp_path):
    page = tmp_path / "compare.html"
    assert (
        main(["compare", *map(str, three), "--format", "html", "--out", str(page), "--labels", "a,<b>,c"])
        == 0
    )
    html = page.read_text()
    assert "<script" not in html and "http" not in html.replace("http://www.w3.org/2000/svg", "")
    profile = tmp_path / "profile"
    dom = subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            f"--user-data-dir={profile}",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    assert 'id="compare-table"' in dom
    for chart in ("chart-score", "chart-steps", "chart-time"):
        svg = re.search(rf"<svg[^>]*id=\"{chart}\"[^>]*>(.*?)</svg>", dom, re.S)
        assert svg and svg.group(1).count("<rect") == 3, chart  # one bar per run
    assert dom.count('badge bad">ORACLE') >= 2 and "&lt;b&gt;" in dom


def test_bad_inputs(three, tmp_path, capsys):
    assert main(["compare", str(three[0]), str(tmp_path)]) == 2
    assert "is not a run directory (no config.json)" in capsys.readouterr().err
    assert main(["compare", str(three[0]), "--labels", "a,b"]) == 2
    assert "--labels names 2 runs, but 1" in capsys.readouterr().err
