"""benchmarks/real_model_steps.py: skipped with its reason without a model, and its whole path
(both settings on the same questions, the table, the ratio) against the recorded fake server."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "real_model_steps.py"


def _script():
    spec = importlib.util.spec_from_file_location("real_model_steps", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _reply(body: dict) -> Reply:
    """A reply each request can read: the schema's first values, the stop and answer lines."""
    fmt = body.get("response_format") or {}
    if fmt.get("type") == "json_schema":
        props = fmt["json_schema"]["schema"]["properties"]
        if "targets" in props:
            parsed = {"targets": [{"name": "sofa", "room": None}], "rooms": ["living room"]}
            parsed["question_type"] = "location"
            return Reply(json.dumps(parsed))
        obj = {k: (["living room"] if k == "rooms" else v["enum"][0]) for k, v in props.items()}
        return Reply(json.dumps(obj), prompt_tokens=100, completion_tokens=10)
    text = json.dumps(body["messages"])
    if "Stop: yes" in text:
        return Reply("Not yet.\nStop: no", prompt_tokens=300, completion_tokens=40)
    if "Answer:" in text:
        return Reply("Answer: A", prompt_tokens=300, completion_tokens=40)
    return Reply("Yes", top_logprobs={"Yes": 0.7, "No": 0.3})


def test_skips_with_the_reason_without_a_model(monkeypatch, capsys, tmp_path):
    monkeypatch.delenv("FASTEQA_TEST_GGUF", raising=False)
    assert _script().main(["--out", str(tmp_path)]) == 0
    assert "skipped: FASTEQA_TEST_GGUF is not set" in capsys.readouterr().out


@pytest.mark.slow
def test_both_settings_on_the_same_questions_against_the_fake_server(monkeypatch, capsys, tmp_path):
    server = FakeChatServer(default=_reply)
    monkeypatch.setenv("FASTEQA_BENCH_FAKE_KEY", "sk-bench")
    try:
        argv = ["--base-url", server.url, "--api-key-env", "FASTEQA_BENCH_FAKE_KEY", "--questions", "1"]
        argv += ["--houses", "1", "--max-steps", "3", "--out", str(tmp_path)]
        assert _script().main(argv) == 0
    finally:
        server.close()
    out = capsys.readouterr().out
    assert "| previous | 1 | 0 | 0 |" in out and "| new | 1 | 0 | 0 |" in out
    assert "new / previous: steps 1.00x, calls/step" in out
    prev = json.loads((tmp_path / "previous" / "results.jsonl").read_text())
    new = json.loads((tmp_path / "new" / "results.jsonl").read_text())
    assert prev["question_id"] == new["question_id"] and prev["oracle_roles"] == new["oracle_roles"] == []
    assert sum(new["model_calls"].values()) < sum(prev["model_calls"].values())
