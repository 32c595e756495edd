"""Signals to a running ``fasteqa eval``: the workers stop, every finished row is kept, the summary
is written, the exit code is 130 (SIGINT) or 143 (SIGTERM) with one line, and no process remains."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from helpers import CHEAP, cli, rows_of, subprocess_env


def _children() -> dict[int, list[int]]:
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        tree.setdefault(ppid, []).append(int(entry))
    return tree


def descendants(pid: int) -> set[int]:
    tree, out, todo = _children(), set(), [pid]
    while todo:
        for child in tree.get(todo.pop(), []):
            if child not in out:
                out.add(child)
                todo.append(child)
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(bench: Path, out: Path, *extra: str) -> subprocess.Popen:
    args = cli("eval", "--benchmark", str(bench), "--out", str(out), "--quiet", "--no-record", *CHEAP)
    return subprocess.Popen(
        [*args, "--trials", "3", *extra],
        env=subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_rows(p: subprocess.Popen, out: Path, n: int, timeout_s: float = 120) -> None:
    t0 = time.monotonic()
    while len(rows_of(out)) < n:
        assert p.poll() is None, p.communicate()
        assert time.monotonic() - t0 < timeout_s
        time.sleep(0.05)


def _check_stopped(out: Path, err: str, name: str) -> list[dict]:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1].startswith(f"fasteqa: stopped by {name}") and "Traceback" not in err, err
    raw = (out / "results.jsonl").read_text()
    assert raw.endswith("\n")  # no torn row
    rows = rows_of(out)
    keys = [(r["question_id"], r["trial"]) for r in rows]
    assert len(keys) == len(set(keys)) and all(r["error"] is None for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_episodes"] == len(rows)  # the summary of what finished
    return rows


@pytest.mark.slow
def test_sigterm_to_a_two_worker_run_leaves_no_process_and_keeps_rows(bench, tmp_path):
    """Acceptance: SIGTERM to the parent of a 2-worker run."""
    out = tmp_path / "run"
    p = _start(bench, out, "--workers", "2")
    _wait_for_rows(p, out, 1)
    family = descendants(p.pid)
    assert len(family) >= 2  # the workers (and the resource tracker)
    p.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    _, err = p.communicate(timeout=10)
    assert p.returncode == 143, err
    while any(alive(c) for c in family) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not [c for c in family if alive(c)], "processes of the run outlived it"
    rows = _check_stopped(out, err, "SIGTERM")
    assert 1 <= len(rows) < 12


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigint_to_the_parent_alone_and_twice_keeps_rows_without_a_traceback(bench, tmp_path, workers):
    out = tmp_path / "run"
    p = _start(bench, out, "--workers", workers)
    _wait_for_rows(p, out, 1)
    family = descendants(p.pid)
    p.send_signal(signal.SIGINT)
    time.sleep(0.05)
    if p.poll() is None:
        p.send_signal(signal.SIGINT)  # a double Ctrl-C
    _, err = p.communicate(timeout=10)
    assert p.returncode == 130, err
    assert 1 <= len(_check_stopped(out, err, "SIGINT")) < 12
    t0 = time.monotonic()
    while any(alive(c) for c in family) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not [c for c in family if alive(c)], "processes of the run outlived it"
