"""Runs against a faulty model server: failed episodes are retried on resume, the pre-flight check
and the circuit breaker stop a run whose endpoint is down, exit codes, and no API key in any file."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest
from helpers import CHEAP, one_line_error, openai_args, rows_of

from fasteqa import rundir
from fasteqa.cli import main

KEY = "sk-fault-suite-SECRET-4f1c9a7e"


def _eval(bench: Path, out: Path, url: str, *extra: str) -> int:
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", *CHEAP, *openai_args(url)]
    return main([*argv, *extra])


@pytest.mark.slow
def test_errors_are_retried_on_resume_and_exit_codes(server, bench, tmp_path, capsys):
    """Acceptance: a run against a server in 500 mode, then the same command against a healthy
    server, leaves zero error rows."""
    out = tmp_path / "run"
    server.mode = "500"
    cmd = ("--limit", "2", "--no-preflight", "--max-model-errors", "0")
    assert _eval(bench, out, server.url, *cmd) == 1  # episodes ended in error: exit 1
    text = capsys.readouterr().out
    assert "2 of 2 episodes ended in error" in text
    rows = rows_of(out)
    assert len(rows) == 2 and all("reasoner request to model 'fault-model'" in r["error"] for r in rows)
    assert all(r["model_error"]["kind"] == "http 500" for r in rows)

    server.mode = "healthy"
    assert _eval(bench, out, server.url, *cmd) == 0
    rows = rows_of(out)
    assert len(rows) == 2 and [r["error"] for r in rows] == [None, None]
    assert len({rundir.row_key(r) for r in rows}) == 2
    assert len(rows_of_file(out / rundir.RETRIED_JSONL)) == 2  # the failed rows are kept aside
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_errors"] == 0


def test_keep_errors_skips_failed_episodes(server, bench, tmp_path, capsys):
    out = tmp_path / "run"
    server.mode = "500"
    cmd = ("--limit", "1", "--no-preflight")
    assert _eval(bench, out, server.url, *cmd) == 1
    server.mode, before = "healthy", server.requests
    capsys.readouterr()
    assert _eval(bench, out, server.url, *cmd, "--keep-errors") == 1  # still the old error row
    assert server.requests == before and len(rows_of(out)) == 1  # nothing was run again


def test_preflight_stops_a_dead_endpoint_in_one_line(server, bench, tmp_path, capsys):
    out = tmp_path / "run"
    server.mode = "500"
    assert _eval(bench, out, server.url) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "pre-flight" in line and "fault-model" in line and server.url in line and "http 500" in line
    assert rows_of(out) == []  # no episode ran


def test_preflight_refuses_a_missing_key(bench, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    argv = ["eval", "--benchmark", str(bench), "--out", str(tmp_path / "r"), "--quiet", *CHEAP]
    argv += ["--set", "perception.parser=openai", "--set", "perception.reasoner=openai"]
    assert main(argv) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "OPENAI_API_KEY holds no API key" in line and "parser, reasoner" in line
    assert rows_of(tmp_path / "r") == []


def test_circuit_breaker_stops_after_n_same_model_errors(server, bench, tmp_path, capsys):
    out = tmp_path / "run"
    server.mode = "500"
    assert _eval(bench, out, server.url, "--no-preflight", "--max-model-errors", "2") == 1
    captured = capsys.readouterr()
    line = one_line_error(captured.err)
    assert "2 consecutive episodes failed with the same reasoner model error" in line and "http 500" in line
    assert len(rows_of(out)) == 2  # of 4: the run stopped
    assert json.loads((out / "summary.json").read_text())["n_episodes"] == 2
    assert "2 of 2 episodes ended in error" in captured.out


def rows_of_file(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _files_holding(root: Path, secret: bytes) -> list[str]:
    return [str(p) for p in root.rglob("*") if p.is_file() and secret in p.read_bytes()]


@pytest.fixture(scope="module")
def echoed(bench, tmp_path_factory):
    """A run against a server that echoes the key in its errors, then the same command against a
    healthy server (so that every writer has written: error rows and tracebacks, then rows,
    caches, episode records and reports); returns the folders and what the commands printed."""
    from fault_server import FaultServer

    tmp = tmp_path_factory.mktemp("echo")
    home, cache, out = tmp / "home", tmp / "cache", tmp / "run"
    printed = []
    with pytest.MonkeyPatch.context() as mp, FaultServer("echo") as server:
        mp.setenv("OPENAI_API_KEY", KEY)
        mp.setenv("HOME", str(home))
        argv = ["--log-level", "debug", *_argv(bench, out, server.url), "--limit", "2", "--no-preflight"]
        argv += ["--set", f"perception.cache_dir={cache}"]
        with contextlib.redirect_stdout(io.StringIO()) as o, contextlib.redirect_stderr(io.StringIO()) as e:
            first = main(argv)
            errors = {str(p): p.read_text() for p in out.glob("episodes/*/t0/error.txt")}
            server.mode = "healthy"
            second = main(argv)
        printed = [o.getvalue(), e.getvalue()]
        sent = list(server.keys)
    return {"out": out, "cache": cache, "home": home, "codes": (first, second), "printed": printed,
            "errors": errors, "sent": sent}  # fmt: skip


@pytest.mark.slow
def test_the_echo_server_really_sent_the_key_back(echoed):
    assert echoed["codes"] == (1, 0) and KEY in echoed["sent"]
    assert len(echoed["errors"]) == 2 and all("key ***" in t for t in echoed["errors"].values())


WRITERS = {
    "results rows": "results.jsonl",
    "rows of retried episodes": "retried.jsonl",
    "summary": "summary.json",
    "run report": "report.html",
    "run log": "run.log",
    "config": "config.json",
    "episode records": "episodes/*/t0/episode.json",
    "episode reports": "episodes/*/t0/episode.html",
}


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_no_writer_puts_the_key_in_its_file(echoed, writer):
    """Acceptance: with a server that echoes the key, no file holds it (one check per writer)."""
    files = sorted(echoed["out"].glob(WRITERS[writer]))
    assert files, writer
    for f in files:
        assert KEY.encode() not in f.read_bytes(), f


def test_the_error_tracebacks_hold_no_key(echoed):
    assert echoed["errors"] and all(KEY not in t and "Traceback" in t for t in echoed["errors"].values())


def test_the_logs_hold_no_key(echoed):
    log = (echoed["out"] / "run.log").read_text()
    assert "key ***" in log and KEY not in log
    assert all(KEY not in text for text in echoed["printed"])


def test_the_response_cache_and_home_hold_no_key(echoed):
    assert list(echoed["cache"].rglob("*.json"))
    for root in (echoed["out"], echoed["cache"], echoed["home"]):
        assert _files_holding(root, KEY.encode()) == [], root


def _argv(bench: Path, out: Path, url: str) -> list[str]:
    return ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", *CHEAP, *openai_args(url)]


def test_only_the_failures_a_command_runs_are_taken_out_of_results(tmp_path):
    from fasteqa.evaluate import EvalOptions, run_evaluation
    from test_evaluate import CHEAP as FAKE_CONFIG
    from test_evaluate import FAKE, make_questions

    qs = make_questions(4, with_boom=True)  # q001-boom fails every time
    out = tmp_path / "run"
    run_evaluation("b", out, FAKE_CONFIG, EvalOptions(components=FAKE, record=False), questions=qs)
    # shard 0/2 (q000, q002) leaves the other shard's failure where it is
    shard = run_evaluation(
        "b", out, FAKE_CONFIG, EvalOptions(components=FAKE, record=False, shard=(0, 2)), questions=qs
    )
    assert shard.n_run == 0 and [r["question_id"] for r in rows_of(out) if r["error"]] == ["q001-boom"]
    again = run_evaluation("b", out, FAKE_CONFIG, EvalOptions(components=FAKE, record=False), questions=qs)
    assert again.n_run == 1 and len(rows_of(out)) == 4
    assert [r["question_id"] for r in rows_of_file(out / rundir.RETRIED_JSONL)] == ["q001-boom"]


def test_preflight_stops_a_hanging_endpoint_quickly(server, bench, tmp_path, capsys):
    server.mode, server.hang_s = "hang", 10.0
    argv = ["eval", "--benchmark", str(bench), "--out", str(tmp_path / "r"), "--quiet", *CHEAP]
    argv += openai_args(server.url, timeout_s=0.5, retries=0)
    assert main(argv) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "pre-flight" in line and "(timeout)" in line and server.url in line


@pytest.mark.slow
def test_malformed_bodies_to_the_parser_fall_back_and_the_episode_runs(server, bench, tmp_path):
    server.mode = "malformed"
    argv = ["eval", "--benchmark", str(bench), "--out", str(tmp_path / "r"), "--quiet", "--limit", "1"]
    argv += [*CHEAP, "--no-preflight", *openai_args(server.url, retries=1)]
    argv += ["--set", "perception.reasoner=semantic"]  # the parser alone on the faulty server
    assert main(argv) == 0
    (row,) = rows_of(tmp_path / "r")
    assert row["error"] is None and server.requests == 2  # asked again once, then the lexical parser


def test_rows_summary_and_report_name_the_served_model_and_fallbacks(server, bench, tmp_path, capsys):
    """The served model id (not the configured alias) and every fallback reach rows, summary,
    report and one CLI warning line."""
    out = tmp_path / "run"
    server.served_model = "qwen2.5-1.5b-instruct-q4_k_m"
    server.mode, server.fail_times = "malformed", 1  # the parser's first request: lexical fallback
    assert _eval(bench, out, server.url, "--limit", "1", "--no-preflight") == 0
    text = capsys.readouterr().out
    warning = [ln for ln in text.splitlines() if ln.startswith("warning:")]
    assert len(warning) == 1 and "1 model fallbacks (parser 1)" in warning[0] and "summary.json" in warning[0]
    (row,) = rows_of(out)
    assert row["served_models"]["reasoner"] == ["qwen2.5-1.5b-instruct-q4_k_m"]
    assert row["fallbacks"] == {"parser": {"parser": 1}}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["served_models"] == row["served_models"]
    assert summary["fallbacks"] == {"parser": 1}
    html = (out / rundir.REPORT_HTML).read_text()
    assert "id='served-models'" in html and "qwen2.5-1.5b-instruct-q4_k_m" in html
    assert "id='fallbacks'" in html


def test_no_fallback_no_warning(server, bench, tmp_path, capsys):
    out = tmp_path / "run"
    assert _eval(bench, out, server.url, "--limit", "1", "--no-preflight") == 0
    assert "warning:" not in capsys.readouterr().out
    (row,) = rows_of(out)
    assert row["fallbacks"] == {} and row["served_models"]["parser"] == ["fault-model"]
