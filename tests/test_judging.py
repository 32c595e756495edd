"""Judging open answers in the runner's own process, and ``fasteqa judge`` on a finished run.

One procedural run (open questions and a multiple-choice one, ``--workers 2``, a model judge
served by the fake OpenAI server) is shared by the tests; each test that changes it works on a copy.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "perception"))

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.cli import main  # noqa: E402

pytestmark = pytest.mark.slow  # one shared run of the real agent with worker processes

CHEAP = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=3"]
CHEAP += ["--set", "agent.spin_views=2"]
GARBAGE = "I would rather not put a number on it."


def judge_reply(body: dict) -> Reply:
    """5 when the candidate equals the reference, else 2; garbage for the prediction "unknown"."""
    text = body["messages"][0]["content"]
    text = text if isinstance(text, str) else " ".join(p.get("text", "") for p in text)
    ref = re.search(r"^(?:Reference|Correct) answer: (.*)$", text, re.M)
    cand = re.search(r"^(?:Predicted answer|Robot's answer): (.*)$", text, re.M)
    if not (ref and cand):
        return Reply("Yes")  # the preflight request
    if cand.group(1) == "unknown":
        return Reply(GARBAGE)
    score = 5 if ref.group(1).strip() == cand.group(1).strip() else 2
    return Reply(f"Score: {score}" if "Reference answer" in text else str(score))


def judge_requests(server: FakeChatServer) -> list[str]:
    out = []
    for r in server.requests:
        content = r.body.get("messages", [{}])[0].get("content", "")
        if isinstance(content, str) and re.search(r"^(Reference|Correct) answer: ", content, re.M):
            out.append(content)
    return out


@pytest.fixture(scope="module")
def server():
    s = FakeChatServer(judge_reply)
    yield s
    s.close()


def model_judge(server: FakeChatServer) -> list[str]:
    return [
        "--set", f"perception.openai.base_url={server.url}",
        "--set", "perception.openai.model=judge-model",
        "--set", "perception.openai.max_retries=0",
    ]  # fmt: skip


@pytest.fixture(scope="module")
def run(tmp_path_factory, server) -> Path:
    """Three open questions and one multiple-choice question of house 0, evaluated with two worker
    processes, open answers judged by the openai judge (``server.eval_requests``: its prompts)."""
    root = tmp_path_factory.mktemp("judging")
    bench = root / "all.jsonl"
    argv = ["bench", "generate", "--houses", "2", "--seed", "0", "--per-house", "40", "-q"]
    assert main([*argv, "--out", str(bench)]) == 0
    rows = [json.loads(line) for line in bench.read_text().splitlines()]
    house0 = [r for r in rows if r["scene_id"] == "procedural:0"]
    picked = [r for r in house0 if r["choices"] is None][:3] + [r for r in house0 if r["choices"]][:1]
    small = root / "bench.jsonl"
    small.write_text("".join(json.dumps(r) + "\n" for r in picked))
    out = root / "run"
    argv = ["eval", "--benchmark", str(small), "--out", str(out), "--workers", "2", "-q", *CHEAP]
    assert main([*argv, "--set", "perception.judge=openai", *model_judge(server)]) == 0
    server.eval_requests = judge_requests(server)
    return out


def rows_of(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "results.jsonl").read_text().splitlines()]


def test_the_parent_alone_judges_and_its_cache_has_no_torn_or_duplicate_line(run, server):
    rows = rows_of(run)
    open_rows = [r for r in rows if r["choices"] is None]
    assert len(open_rows) == 3 and len(rows) == 4
    lines = (run / "judge_cache.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]  # every line is whole JSON
    keys = [r["key"] for r in records]
    assert len(keys) == len(set(keys))  # no duplicate
    answered = {(r["question"], r["answer"], r["prediction"]) for r in open_rows if r["prediction"]}
    rated = [r for r in open_rows if r["judge"]["source"] == "judge"]
    assert {(r["question"], r["answer"], r["prediction"]) for r in records} == {
        (r["question"], r["answer"], r["prediction"]) for r in rated
    }
    # One request per distinct answered open row, all from the one process that writes the cache.
    assert len(server.eval_requests) == len(answered) and len(records) == len(rated)
    for r in open_rows:
        assert r["judge"]["backend"] == "openai" and r["judge"]["kind"] == "model"
        assert r["judge"]["prompt"] == "default" and len(r["judge"]["prompt_sha256"]) == 64
        assert r["llm_score"] in (1, 2, 5)
    mc = next(r for r in rows if r["choices"])
    assert mc["judge"] is None and mc["llm_score"] is None
    summary = json.loads((run / "summary.json").read_text())
    assert summary["judge"]["label"] == "LLM-Match" and summary["judge"]["kind"] == "model"
    assert "LLM-Match (%)" in (run / "report.html").read_text()
    # The workers never touch the cache: the episode they recorded holds the unscored row.
    ep = json.loads((run / open_rows[0]["episode_dir"] / "episode.json").read_text())
    assert ep["row"]["llm_score"] is None and ep["row"]["judge"] is None


REWRITTEN = ("results.jsonl", "summary.json", "report.html", "judge_cache.jsonl", ".lock")


def _snapshot(run: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(run)): p.read_bytes()
        for p in sorted(run.rglob("*"))
        if p.is_file() and p.name not in REWRITTEN
    }


def test_fasteqa_judge_changes_only_the_scores(run, server, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    before_rows, before_files = rows_of(copy), _snapshot(copy)
    n_before = len(judge_requests(server))
    argv = ["judge", str(copy), "--judge", "openai", "--prompt", "openeqa", "-q"]
    assert main([*argv, *model_judge(server)]) == 0
    printed = capsys.readouterr().out
    after_rows = rows_of(copy)
    assert _snapshot(copy) == before_files  # config.json, episodes/, run.log: not touched
    assert len(after_rows) == len(before_rows)
    scored = {"llm_score", "judge"}
    for old, new in zip(before_rows, after_rows, strict=True):
        assert list(old) == list(new)  # same keys, same order
        for key in old:
            if key not in scored or old["choices"]:
                assert json.dumps(old[key]) == json.dumps(new[key]), key
    # Every open row was scored with the OpenEQA prompt; its requests carried that prompt.
    asked = judge_requests(server)[n_before:]
    assert asked and all("Reply with the number alone." in a for a in asked)
    from fasteqa.perception.shared.prompts import load

    sha = hashlib.sha256(load("judge_openeqa").encode()).hexdigest()
    for r in after_rows:
        if r["choices"] is None:
            assert r["judge"]["prompt"] == "openeqa" and r["judge"]["prompt_sha256"] == sha
    summary = json.loads((copy / "summary.json").read_text())
    assert summary["judge"]["judges"][0]["prompt"] == "openeqa"
    assert "scored 3 open answers with the model judge openai, prompt openeqa" in printed
    assert "LLM-Match" in printed


def test_a_garbage_reply_is_a_counted_per_row_fallback(run, server, tmp_path):
    # The fake judge answers garbage for the prediction "unknown": one open row of a copy is made to
    # answer it (whether an episode of the run did so by itself depends on the agent).
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    rows = rows_of(copy)
    first_open = next(i for i, r in enumerate(rows) if r["choices"] is None)
    rows[first_open]["prediction"] = "unknown"
    (copy / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["judge", str(copy), "--judge", "openai", "-q", *model_judge(server)]) == 0
    rows = [r for r in rows_of(copy) if r["choices"] is None]
    failed = [r for r in rows if r["prediction"] == "unknown"]
    assert failed and failed[0]["question_id"] == rows[0]["question_id"]  # the row made to say it
    assert all(r["llm_score"] == 1 and r["judge"]["source"] == "failed" for r in failed)
    assert "no 1..5 score in reply" in failed[0]["judge"]["error"]
    summary = json.loads((copy / "summary.json").read_text())
    assert summary["fallbacks"]["judge_failed"] == len(failed) == summary["judge"]["n_failed"]


def test_lexical_judge_is_labelled_lexical_match(run, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    with open(copy / "results.jsonl", "a") as f:
        f.write('{"question_id": "killed-mid-wri')  # a partial run: the torn line is dropped
    assert main(["judge", str(copy), "--judge", "lexical", "-q"]) == 0
    assert len(rows_of(copy)) == len(rows_of(run))
    printed = capsys.readouterr().out
    summary = json.loads((copy / "summary.json").read_text())
    assert summary["judge"]["label"] == "lexical match" and summary["fallbacks"].get("judge_failed") is None
    assert "lexical match" in printed and "LLM-Match" not in printed
    report = (copy / "report.html").read_text()
    assert "lexical match (%)" in report and "LLM-Match" not in report
    assert all(r["judge"]["kind"] == "lexical" for r in rows_of(copy) if r["choices"] is None)


def test_bad_prompt_file_and_bad_backend_are_one_clear_line(run, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    before = (copy / "results.jsonl").read_bytes()
    prompt = tmp_path / "mine.txt"
    prompt.write_text('Grade {question} against {answer}. Reply as {"score": N}.')
    assert main(["judge", str(copy), "--judge", "openai", "--prompt", str(prompt)]) == 2
    err = capsys.readouterr().err
    assert "missing placeholder(s) ['prediction']" in err and err.count("\n") == 1
    assert main(["judge", str(copy), "--judge", "hf"]) == 2
    assert "cannot serve the judge role" in capsys.readouterr().err
    assert main(["judge", str(copy), "--prompt", "openeqa", "--judge", "lexical"]) == 2
    assert "lexical judge and reads no prompt" in capsys.readouterr().err
    assert main(["judge", str(tmp_path / "nothing")]) == 2
    assert "is not a run directory" in capsys.readouterr().err
    assert (copy / "results.jsonl").read_bytes() == before


def test_a_killed_rejudge_loses_nothing_and_a_dead_judge_changes_nothing(run, tmp_path, monkeypatch):
    from fasteqa.errors import ModelResponseError
    from fasteqa.perception import factory
    from fasteqa.tables import rejudge

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    before = (copy / "results.jsonl").read_bytes()

    class Dying:
        """Rates once, then the process is 'killed' (an exception that is not a model error)."""

        judge_kind = "model"

        def __init__(self):
            self.calls = 0

        def score(self, question, answer, prediction, extra_answers=()):
            self.calls += 1
            if self.calls > 1:
                raise KeyboardInterrupt
            return 4

    monkeypatch.setattr(factory, "build_judge", lambda config: Dying())
    with pytest.raises(KeyboardInterrupt):
        rejudge.rejudge_run(copy)
    assert (copy / "results.jsonl").read_bytes() == before  # nothing half-written
    cache = (copy / "judge_cache.jsonl").read_text().splitlines()
    assert json.loads(cache[-1])["score"] == 4  # the judgment made before the kill is kept

    class Dead:
        def score(self, *a, **k):
            raise ModelResponseError("judge request to model 'm' failed (connection)")

    monkeypatch.setattr(factory, "build_judge", lambda config: Dead())
    with pytest.raises(ModelResponseError, match="failed on all .* answers .* left as it was"):
        rejudge.rejudge_run(copy, judge="lexical")
    assert (copy / "results.jsonl").read_bytes() == before
