"""The run directory under hostile use: identity by benchmark content, the lock, collision-free
episode folders, typed --set, and one-line errors for bad paths and files."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from helpers import CHEAP, cli, one_line_error, rows_of, subprocess_env

from fasteqa import rundir
from fasteqa.cli import main


def _eval(bench: Path, out: Path, *extra: str) -> int:
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", "--no-record", *CHEAP]
    return main([*argv, *extra])


# ----------------------------------------------------------------------------- identity


def test_run_identity_is_the_benchmark_content(bench, tmp_path, capsys):
    out = tmp_path / "run"
    assert _eval(bench, out, "--limit", "1") == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["benchmark_path"] == str(bench.resolve())
    assert cfg["benchmark_sha256"] == __import__("hashlib").sha256(bench.read_bytes()).hexdigest()
    # The same content by another path resumes.
    moved = tmp_path / "elsewhere" / "copy.jsonl"
    moved.parent.mkdir()
    shutil.copy(bench, moved)
    capsys.readouterr()
    assert _eval(moved, out, "--limit", "1") == 0
    assert len(rows_of(out)) == 1
    # Another file under the same name is another run: refused in one line naming both hashes.
    other = tmp_path / "b.jsonl"
    lines = bench.read_text().splitlines(keepends=True)
    other.write_text("".join(reversed(lines)))
    assert _eval(other, out, "--limit", "1") == 2
    line = one_line_error(capsys.readouterr().err)
    old, new = cfg["benchmark_sha256"][:12], __import__("hashlib").sha256(other.read_bytes()).hexdigest()[:12]
    assert f"saved sha256 {old}" in line and f"now sha256 {new}" in line


def test_demo_with_another_seed_into_the_same_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--questions", "1", "--quiet"]) == 0
    assert main(["demo", "--out", str(out), "--questions", "1", "--seed", "5", "--quiet"]) == 2
    assert "another house or question set" in one_line_error(capsys.readouterr().err)
    assert len(rows_of(out)) == 1


# ----------------------------------------------------------------------------- lock


def test_a_locked_run_directory_is_refused_naming_the_holder(bench, tmp_path, capsys):
    out = tmp_path / "run"
    with rundir.RunLock(out):
        assert _eval(bench, out, "--limit", "1") == 2
        line = one_line_error(capsys.readouterr().err)
        assert f"in use by another fasteqa run (pid {os.getpid()})" in line
    assert _eval(bench, out, "--limit", "1") == 0  # released


@pytest.mark.slow
def test_two_concurrent_evals_one_refuses_no_duplicates(bench, tmp_path):
    """Acceptance: two concurrent ``fasteqa eval`` into one directory."""
    out = tmp_path / "run"
    args = cli("eval", "--benchmark", str(bench), "--out", str(out), "--quiet", "--no-record", *CHEAP)
    args += ["--trials", "2"]
    env = subprocess_env()
    procs = [
        subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    results = [(p.wait(timeout=240), *p.communicate()) for p in procs]
    codes = [r[0] for r in results]
    assert sorted(codes) == [0, 2], results
    winner = procs[codes.index(0)]
    refused = results[codes.index(2)]
    assert f"in use by another fasteqa run (pid {winner.pid})" in one_line_error(refused[2])
    keys = [rundir.row_key(r) for r in rows_of(out)]
    assert len(keys) == len(set(keys)) == 8


# ----------------------------------------------------------------------------- episode folders


def test_episode_folders_do_not_collide_and_the_report_links_each_row(tmp_path):
    from fasteqa.evaluate import EvalOptions, run_evaluation
    from fasteqa.report import EPISODE_REPORT, RUN_REPORT
    from fasteqa.types import Question
    from test_evaluate import CHEAP as FAKE_CONFIG
    from test_evaluate import FAKE

    # (the test double fails on some episodes of "." and "..", as it reads a number from the id:
    # their error.txt must land in their own folders too)
    ids = ["q001/b", "q001_b", "q002 b", ".", ".."]
    qs = [Question(q, "procedural:0", f"Where is {q}?", ("x", "y"), "A", category="location") for q in ids]
    names = {rundir.episode_dir_name(q, 0) for q in ids}
    assert len(names) == len(ids) and all(".." not in n.split("/") for n in names)
    assert rundir.episode_dir_name("a/b", 1).endswith("/t1")
    out = tmp_path / "run"
    opts = EvalOptions(components=FAKE, trials=2, episode_report=EPISODE_REPORT, run_report=RUN_REPORT)
    outcome = run_evaluation("bench", out, FAKE_CONFIG, opts, questions=qs)
    dirs = [r["episode_dir"] for r in outcome.rows]
    assert len(set(dirs)) == len(ids) * 2
    report = (out / "report.html").read_text()
    for r in outcome.rows:
        folder = out / r["episode_dir"]
        assert folder.resolve().is_relative_to((out / "episodes").resolve())
        if r["error"]:
            assert r["question_id"] in (".", "..") and (folder / "error.txt").exists()
            continue
        episode = json.loads((folder / "episode.json").read_text())
        assert episode["question"]["question_id"] == r["question_id"]
        assert episode["row"]["trial"] == r["trial"]
        assert f"{r['episode_dir']}/episode.html" in report
        assert "../../../report.html" in (folder / "episode.html").read_text()


# ----------------------------------------------------------------------------- typed --set


@pytest.mark.parametrize(
    "override, message",
    [
        ("agent.memory=5", "agent.memory is a config section and cannot be replaced by 5"),
        ("agent=", "agent is a config section and cannot be replaced by ''"),
        ("agent.budget_factor=Infinity", "agent.budget_factor must be a finite number, got inf"),
        ("agent.budget_factor=NaN", "agent.budget_factor must be a finite number"),
        ("agent.memory.k=2.5", "agent.memory.k must be an integer, got 2.5"),
        ("agent.memory.k=true", "agent.memory.k must be an integer, got True"),
        ("camera.hfov_deg=wide", "camera.hfov_deg must be a number, got 'wide'"),
        ("agent.chain_of_thought=1", "agent.chain_of_thought must be true or false, got 1"),
        ("perception.openai.timeout_s=-Infinity", "perception.openai.timeout_s must be a finite number"),
        ('perception.hf={"clip_model": 5}', "perception.hf.clip_model must be a string or null, got 5"),
    ],
)
def test_typed_set_refuses_in_one_line(override, message, bench, tmp_path, capsys):
    out = tmp_path / "run"
    assert _eval(bench, out, "--set", override) == 2
    assert message in one_line_error(capsys.readouterr().err)
    assert not out.exists()  # nothing written, nothing in config.json


def test_well_typed_set_values_still_work(tmp_path, capsys):
    from fasteqa.agent.registry import get_preset

    c = get_preset("fast-eqa").with_overrides(
        {"agent.budget_factor": 2, "agent.max_steps": None, "perception.room_vocabulary": ["kitchen"]}
    )
    assert c.agent.budget_factor == 2 and c.perception.room_vocabulary == ("kitchen",)


# ----------------------------------------------------------------------------- one-line errors


def test_out_that_is_a_file_is_one_line(bench, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert _eval(bench, f) == 2
    assert "is a file" in one_line_error(capsys.readouterr().err)
    assert main(["demo", "--out", str(f), "--quiet"]) == 2
    assert "is a file" in one_line_error(capsys.readouterr().err)
    argv = ["bench", "generate", "--houses", "1", "--seed", "0", "--quiet"]
    assert main([*argv, "--out", str(f / "b.jsonl")]) == 2
    assert "is a file" in one_line_error(capsys.readouterr().err)
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert "is a directory" in one_line_error(capsys.readouterr().err)


def test_report_of_a_row_without_question_id_is_one_line(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.jsonl").write_text('{"trial": 0, "error": null}\n')
    assert main(["report", str(run), "--quiet"]) == 2
    assert "results.jsonl:1: results row has no question_id" in one_line_error(capsys.readouterr().err)


def test_empty_benchmark_and_empty_question_are_refused(tmp_path, capsys):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("\n")
    assert _eval(empty, tmp_path / "run") == 2
    assert "holds no questions" in one_line_error(capsys.readouterr().err)
    assert main(["run", "--scene", "procedural:0", "--question", "  ", "--out", str(tmp_path / "q")]) == 2
    assert "--question must not be empty" in one_line_error(capsys.readouterr().err)


def test_a_utf8_bom_is_accepted_in_jsonl(bench, tmp_path):
    from fasteqa.bench import load_benchmark

    bom = tmp_path / "bom.jsonl"
    bom.write_bytes(b"\xef\xbb\xbf" + bench.read_bytes())
    ids = [q.question_id for q in load_benchmark(str(bench))]
    assert [q.question_id for q in load_benchmark(str(bom))] == ids


def test_stale_summary_temporaries_are_removed_on_the_next_write(tmp_path):
    (tmp_path / "summary.json.abc123.tmp").write_text("{")
    rundir.write_json_atomic(tmp_path / "summary.json", {"n": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_default_run_folders_are_unique(capsys, monkeypatch):
    from fasteqa.cli import commands

    monkeypatch.setattr(commands, "timestamp", lambda: "20260101-000000")
    argv = ["run", "--scene", "procedural:0", "--question", "Where is the sofa?", "--dry-run"]
    assert main(argv) == 0
    assert f"runs/run-20260101-000000-{os.getpid()}" in capsys.readouterr().out
