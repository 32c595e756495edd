"""The benchmark-kind registry: built-in kinds, a toy kind registered from a test module, the
metric selection and the values other packages derive from it."""

from __future__ import annotations

import importlib
import json

import pytest

from fasteqa.bench import load_benchmark, metrics, parse_spec
from fasteqa.bench.registry import (
    BENCHMARKS,
    benchmark_kind_of_rows,
    benchmark_kinds,
    metric_family,
    register_benchmark,
    spec_help,
)
from fasteqa.errors import ConfigError, DataFormatError
from fasteqa.runner import simulators as runner_sims
from fasteqa.types import Question

BUILTIN = ("procedural", "hm-eqa", "mt-hm3d", "express", "a-eqa", "open-eqa")


@pytest.fixture
def toy():
    module = importlib.import_module("toy_benchmark")
    BENCHMARKS.register(module.SPEC, replace=True)
    yield module
    BENCHMARKS.unregister("toy-bench")


def test_builtin_kinds_and_derived_values():
    assert benchmark_kinds()[:6] == BUILTIN
    assert metrics.BENCHMARK_KINDS[:6] == BUILTIN
    assert metrics.MULTIPLE_CHOICE_KINDS == ("hm-eqa", "mt-hm3d")
    assert metrics.OPEN_KINDS == ("express", "a-eqa", "open-eqa")
    families = ["mixed", "choice", "choice", "express", "openeqa", "openeqa"]
    assert [metric_family(k) for k in BUILTIN] == families
    assert [runner_sims.default_kind(k) for k in BUILTIN] == ["procedural"] + ["habitat"] * 5
    assert "hm-eqa:CSV[,POSES_CSV]" in spec_help()


def test_unknown_kind_is_one_clear_error(tmp_path):
    valid = "valid: procedural, hm-eqa, mt-hm3d, express, a-eqa, open-eqa"
    with pytest.raises(ConfigError, match=f"unknown benchmark kind 'nope'; {valid}"):
        load_benchmark("nope:x.csv")
    with pytest.raises(ConfigError, match="unknown benchmark kind 'nope'"):
        metrics.summarize([], "nope")
    with pytest.raises(ConfigError, match="unknown benchmark kind 'nope'"):
        benchmark_kind_of_rows([{"benchmark": "nope"}])
    row = {"question_id": "a", "scene_id": "procedural:1", "question": "q?", "answer": "sofa",
           "category": "other", "benchmark": "nope"}
    path = tmp_path / "b.jsonl"
    path.write_text(json.dumps(row) + "\n")
    with pytest.raises(DataFormatError, match="unknown benchmark 'nope'; valid: procedural") as e:
        load_benchmark(str(path))
    assert "b.jsonl" in str(e.value) and "1" in str(e.value)
    with pytest.raises(ConfigError, match="unknown metric 'sr'"):
        register_benchmark("bad", "x:y", metric="sr")


def test_toy_kind_is_loaded_and_scored(toy, tmp_path):
    path = tmp_path / "toy.txt"
    path.write_text("Where is the sofa?|kitchen;living room|B\nIs the tv on?|yes;no|A\n")
    assert parse_spec(f"toy-bench:{path}") == ("toy-bench", [str(path)])
    questions = load_benchmark(f"toy-bench:{path}")
    assert [q.question_id for q in questions] == ["toy-1", "toy-2"]
    assert questions[0].choices == ("kitchen", "living room") and questions[0].benchmark == "toy-bench"
    with pytest.raises(DataFormatError, match="at most 1 comma-separated"):
        load_benchmark(f"toy-bench:{path},{path}")
    rows = [
        {"question_id": "toy-1", "benchmark": "toy-bench", "choices": ["a", "b"], "correct": True,
         "prediction": "B", "gt_path_length_m": 2.0, "path_length_m": 3.0, "steps": 4, "max_steps": 8},
        {"question_id": "toy-2", "benchmark": "toy-bench", "choices": ["a", "b"], "correct": False,
         "prediction": "B", "gt_path_length_m": 2.0, "path_length_m": 3.0, "steps": 8, "max_steps": 8},
    ]
    assert benchmark_kind_of_rows(rows) == "toy-bench"
    summary = metrics.summarize(rows, benchmark_kind_of_rows(rows))
    assert summary["success_rate"] == 50.0 and summary["llm_match"] is None
    assert summary["e_path"] is None and summary["trials"]["metric"] == "success_rate"
    assert "toy-bench" in metrics.BENCHMARK_KINDS
    assert runner_sims.default_kind("toy-bench") == "procedural"
    assert runner_sims.missing_start(questions[0]) is None


def test_kind_of_rows():
    assert benchmark_kind_of_rows([]) == "procedural"
    assert benchmark_kind_of_rows([{"question_id": "a"}]) == "procedural"
    assert benchmark_kind_of_rows([{"benchmark": "hm-eqa"}] * 2) == "hm-eqa"
    assert benchmark_kind_of_rows([{"benchmark": "hm-eqa"}, {"benchmark": "express"}]) == "procedural"


def test_start_pose_rule_comes_from_the_kind():
    for kind in BUILTIN:
        reason = runner_sims.missing_start(Question("q", "00800-X", "?", benchmark=kind))
        assert (reason is not None) == BENCHMARKS.get(kind).needs_start_pose
    reason = runner_sims.missing_start(Question("q", "00800-X", "?", benchmark="open-eqa"))
    assert reason.endswith("(OpenEQA v0 gives none: use the a-eqa: questions, which do)")
