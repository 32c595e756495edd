"""Runs against a faulty model server: failed episodes are retried on resume, the pre-flight check
and the circuit breaker stop a run whose endpoint is down, exit codes, and no API key in any file."""

from __future__ import annotations

import json
from pathlib import Path

from helpers import CHEAP, one_line_error, openai_args, rows_of

from fasteqa import rundir
from fasteqa.cli import main

KEY = "sk-fault-suite-SECRET-4f1c9a7e"


def _eval(bench: Path, out: Path, url: str, *extra: str) -> int:
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", *CHEAP, *openai_args(url)]
    return main([*argv, *extra])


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


def test_no_file_holds_the_key_when_the_server_echoes_it(server, bench, tmp_path, capsys, monkeypatch):
    """Acceptance: with a server that echoes the key, no file under the run directory, the cache
    or ~/.cache holds it. One check per writer: rows, error.txt tracebacks, run.log, summary,
    report, response cache, episode records."""
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    home = tmp_path / "home"
    monkeypatch.setenv("HOME", str(home))
    cache, out = tmp_path / "cache", tmp_path / "run"
    extra = ("--limit", "2", "--no-preflight", "--set", f"perception.cache_dir={cache}")
    server.mode = "echo"
    assert main(["--log-level", "debug", *_argv(bench, out, server.url), *extra]) == 1
    assert KEY in server.keys  # the key was sent, and echoed back in the error bodies
    rows = rows_of(out)
    assert all("upstream rejected the request made with key ***" in r["error"] for r in rows)
    error_txt = list(out.glob("episodes/*/t0/error.txt"))
    assert len(error_txt) == 2 and all("key ***" in p.read_text() for p in error_txt)
    assert "key ***" in (out / "run.log").read_text()
    # then healthy: the cache, the episode records and the reports are written too
    server.mode = "healthy"
    assert main(["--log-level", "debug", *_argv(bench, out, server.url), *extra]) == 0
    assert list(cache.rglob("*.json")) and list(out.glob("episodes/*/t0/episode.json"))
    for name in ("results.jsonl", "retried.jsonl", "summary.json", "report.html", "run.log", "config.json"):
        assert (out / name).exists(), name
    captured = capsys.readouterr()
    assert KEY not in captured.out and KEY not in captured.err
    for root in (out, cache, home):
        assert _files_holding(root, KEY.encode()) == [], root


def _argv(bench: Path, out: Path, url: str) -> list[str]:
    return ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", *CHEAP, *openai_args(url)]
