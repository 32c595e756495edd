"""A-EQA ground-truth path lengths: the rows' ``gt_dist``, a side file (``a-eqa:JSON,gt=PATHS``),
``bench info``'s ``n_with_gt_path`` and E_path over A-EQA rows."""

import json
from pathlib import Path

import pytest

from fasteqa.bench import load_benchmark
from fasteqa.bench.info import benchmark_info, format_info
from fasteqa.bench.metrics import summarize
from fasteqa.cli import main
from fasteqa.errors import DataFormatError


def _item(qid: str, **extra) -> dict:
    return {
        "question": f"What is in room {qid}?",
        "answer": "a lamp",
        "category": "object recognition",
        "question_id": qid,
        "episode_history": "00826-BFRyYbPCCPE",
        "position": [1.0, 0.1, 2.0],
        "rotation": [1.0, 0.0, 0.0, 0.0],
        **extra,
    }


@pytest.fixture()
def questions(tmp_path: Path) -> Path:
    f = tmp_path / "aeqa.json"
    f.write_text(json.dumps([_item("a", gt_dist=4.5), _item("b"), _item("c", gt_dist=None)]), "utf-8")
    return f


def _paths(tmp_path: Path, data, name: str = "paths.json") -> Path:
    f = tmp_path / name
    f.write_text(data if isinstance(data, str) else json.dumps(data), "utf-8")
    return f


def test_gt_dist_from_rows(questions: Path):
    qs = {q.question_id: q for q in load_benchmark(f"a-eqa:{questions}")}
    assert qs["a"].gt_path_length_m == 4.5
    assert qs["b"].gt_path_length_m is None and qs["c"].gt_path_length_m is None
    assert benchmark_info(f"a-eqa:{questions}")["n_with_gt_path"] == 1


def test_gt_dist_from_a_side_file(questions: Path, tmp_path: Path):
    side = _paths(tmp_path, {"b": 7, "c": 2.25})
    spec = f"a-eqa:{questions},gt={side}"
    qs = {q.question_id: q for q in load_benchmark(spec)}
    assert (qs["a"].gt_path_length_m, qs["b"].gt_path_length_m, qs["c"].gt_path_length_m) == (4.5, 7.0, 2.25)
    info = benchmark_info(spec)
    assert info["n_with_gt_path"] == 3 and "3 with a ground-truth path length" in format_info(info)
    # The side file wins over a row's value; a list of reference-style rows is read too.
    listed = _paths(tmp_path, [{"question_id": "a", "gt_dist": 1.0, "question": "x"}], "ref.json")
    (a, *_) = load_benchmark(f"a-eqa:{questions},gt={listed}")
    assert a.gt_path_length_m == 1.0


@pytest.mark.parametrize(
    "content, match",
    [
        ('{"a": 1.0,\n "b": }', r"paths\.json:2: invalid JSON"),
        ({"a": "far"}, r"path length of 'a' must be a number of metres >= 0, got 'far'"),
        ({"a": -1}, r"path length of 'a' must be a number of metres >= 0, got -1"),
        ({"a": True}, r"path length of 'a' must be a number of metres >= 0, got True"),
        ({"zz": 3.0, "yy": 1.0}, r"paths\.json: none of the 2 question id\(s\) with a path length .*'yy'"),
        ('"a"', r"expected a JSON object \{question_id: metres\} or a list, got str"),
        ([{"question_id": "a"}], r"paths\.json:1: missing key\(s\) gt_dist"),
    ],
)
def test_bad_side_files(questions: Path, tmp_path: Path, content, match):
    side = _paths(tmp_path, content)
    with pytest.raises(DataFormatError, match=match):
        load_benchmark(f"a-eqa:{questions},gt={side}")


def test_bad_rows_and_specs(questions: Path, tmp_path: Path):
    bad = _paths(tmp_path, [_item("a", gt_dist="3 m")], "rows.json")
    with pytest.raises(DataFormatError, match=r"rows\.json:1: gt_dist must be a number of metres"):
        load_benchmark(f"a-eqa:{bad}")
    with pytest.raises(DataFormatError, match=r"unknown option paths= .*valid: gt=FILE"):
        load_benchmark(f"a-eqa:{questions},paths=x.json")
    with pytest.raises(DataFormatError, match=r"express: unknown option gt= .*valid: none"):
        load_benchmark(f"express:{questions},gt=x.json")
    with pytest.raises(DataFormatError, match="does not exist|not found|no such"):
        load_benchmark(f"a-eqa:{questions},gt={tmp_path / 'missing.json'}")


def test_e_path_is_computed_for_a_eqa_rows():
    rows = [
        {"question_id": "a", "choices": None, "answer": "x", "prediction": "x", "llm_score": 5,
         "gt_path_length_m": 4.0, "path_length_m": 8.0, "error": None, "benchmark": "a-eqa"},
        {"question_id": "b", "choices": None, "answer": "x", "prediction": "y", "llm_score": 3,
         "gt_path_length_m": 6.0, "path_length_m": 3.0, "error": None, "benchmark": "a-eqa"},
    ]  # fmt: skip
    s = summarize(rows, "a-eqa")
    # δ = (σ-1)/4: 1·4/8 and 0.5·6/6 -> (50 + 50) / 2
    assert s["e_path"] == pytest.approx(50.0)
    assert summarize([dict(r, gt_path_length_m=None) for r in rows], "a-eqa")["e_path"] is None


def test_bench_info_json_reports_n_with_gt_path(questions: Path, tmp_path: Path, capsys):
    side = _paths(tmp_path, {"b": 2.0})
    assert main(["bench", "info", f"a-eqa:{questions},gt={side}", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_with_gt_path"] == 2
    bad = _paths(tmp_path, {"nope": 2.0}, "bad.json")
    assert main(["bench", "info", f"a-eqa:{questions},gt={bad}", "--json"]) != 0
    assert "'nope'" in capsys.readouterr().err


def test_a_superset_path_file_is_accepted_and_counted(questions: Path, tmp_path: Path, capsys):
    # The released path-length file covers more questions than the split being run (557 vs 184):
    # the extra entries are ignored and counted, a question of the split without an entry stays.
    side = _paths(tmp_path, {"b": 2.0, "c": 3.0, "x1": 1.0, "x2": 5.0, "x3": 6.0})
    spec = f"a-eqa:{questions},gt={side}"
    qs = {q.question_id: q for q in load_benchmark(spec)}
    assert sorted(qs) == ["a", "b", "c"]
    assert (qs["a"].gt_path_length_m, qs["b"].gt_path_length_m, qs["c"].gt_path_length_m) == (4.5, 2.0, 3.0)
    assert main(["bench", "info", spec, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_questions"] == 3 and info["n_with_gt_path"] == 3
    assert info["gt_paths"] == {
        "file": str(side), "n_entries": 5, "n_used": 2, "n_ignored": 3,
        "n_questions_without": 1, "questions_without": ["a"],
    }  # fmt: skip
    text = format_info(benchmark_info(spec))
    assert "5 entries, 2 used, 3 ignored" in text and "1 question(s) without one: a" in text
    # A question without any path length (no row value, no entry) is reported as such.
    partial = _paths(tmp_path, {"b": 2.0, "x1": 1.0}, "partial.json")
    info = benchmark_info(f"a-eqa:{questions},gt={partial}")
    assert info["n_with_gt_path"] == 2 and info["gt_paths"]["questions_without"] == ["a", "c"]
