"""Benchmark files and house generator versions: ``generator`` in every row made by version 2 (the
default), no key for version 1, which regenerates the files made before versions were recorded
byte for byte; the loader reads a missing key as version 1."""

from __future__ import annotations

import hashlib
import json

import pytest

from fasteqa.bench import load_benchmark
from fasteqa.bench.procedural.generator import generate_benchmark, write_jsonl
from fasteqa.cli import main
from fasteqa.errors import ConfigError, DataFormatError
from fasteqa.rundir.files import benchmark_identity
from fasteqa.types import Pose, Question

# sha256 of generate_benchmark([3, 90], per_house=4, rng_seed=0) written as JSON lines by the
# generator before versions existed (house 90 is furnished differently by version 2).
V1_FILE_SHA256 = "96327935cc99a349eea15f9b1a01be49d086681abdfeb3d3e4d4f6b896d97051"


def _sha(rows) -> str:
    data = "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in rows).encode("utf-8")
    return hashlib.sha256(data).hexdigest()


@pytest.fixture(scope="module")
def rows_by_version():
    return {v: generate_benchmark([3, 90], per_house=4, rng_seed=0, generator_version=v) for v in (1, 2)}


def test_version_1_regenerates_the_files_of_before_byte_for_byte(rows_by_version):
    assert _sha(rows_by_version[1]) == V1_FILE_SHA256
    assert all("generator" not in r for r in rows_by_version[1])


def test_the_default_writes_version_2_in_every_row(rows_by_version):
    assert {r["generator"] for r in generate_benchmark([3], per_house=2, rng_seed=0)} == {2}
    assert {r["generator"] for r in rows_by_version[2]} == {2}
    # House 90 is furnished differently, so its questions (evidence ids) differ.
    v1, v2 = ([r["evidence"] for r in rows_by_version[v] if r["scene_id"] == "procedural:90"] for v in (1, 2))
    assert v1 != v2


def test_an_unknown_version_is_refused():
    with pytest.raises(ConfigError, match="generator_version must be one of"):
        generate_benchmark([3], per_house=1, rng_seed=0, generator_version=7)


def test_the_loader_reads_the_version_and_a_missing_key_as_version_1(tmp_path, rows_by_version):
    old, new = tmp_path / "old.jsonl", tmp_path / "new.jsonl"
    write_jsonl(rows_by_version[1], old)
    write_jsonl(rows_by_version[2], new)
    assert {q.generator for q in load_benchmark(str(old))} == {1}
    assert {q.generator for q in load_benchmark(str(new))} == {2}
    bad = tmp_path / "bad.jsonl"
    write_jsonl([{**rows_by_version[2][0], "generator": "2"}], bad)
    with pytest.raises(DataFormatError, match="generator must be a version number"):
        load_benchmark(str(bad))


def test_questions_without_a_version_keep_their_identity():
    # The identity of a benchmark given as questions (fasteqa run), computed before the field existed.
    q = Question("q", "procedural:3", "Where is the sofa?", init_pose=Pose(1.0, 2.0, 0.5))
    assert benchmark_identity("question:x", [q])[0] == (
        "f79789f2d90aa89bc5ecf05b28e138c942d15c03a6c86089aed889982c931526"
    )


def test_bench_generate_writes_the_version_asked_for(tmp_path, capsys):
    out = tmp_path / "b.jsonl"
    generate = ["bench", "generate", "--houses", "1", "--seed", "3", "--per-house", "2", "--out", str(out)]
    assert main([*generate, "--quiet", "--generator", "1"]) == 0
    assert "house generator 1" in capsys.readouterr().out
    assert all("generator" not in json.loads(line) for line in out.read_text().splitlines())
    assert main([*generate, "--quiet", "--generator", "3"]) != 0
    assert "--generator must be one of 1, 2, got 3" in capsys.readouterr().err


def test_eval_runs_a_file_in_the_houses_of_its_version(tmp_path):
    # House 90 is furnished differently by the two versions, so its navigable area tells them apart.
    from fasteqa.sim.procedural import HouseConfig, ProceduralSimulator

    cheap = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=1"]
    for version in (1, 2):
        bench, run = tmp_path / f"v{version}.jsonl", tmp_path / f"run{version}"
        write_jsonl(generate_benchmark([90], per_house=1, rng_seed=0, generator_version=version), bench)
        argv = ["eval", "--benchmark", str(bench), "--out", str(run), "--quiet", "--no-record", *cheap]
        assert main(argv) == 0
        (row,) = [json.loads(line) for line in (run / "results.jsonl").read_text().splitlines()]
        sim = ProceduralSimulator(90, assets="primitive", house=HouseConfig(generator_version=version))
        assert row["navigable_area_m2"] == pytest.approx(sim.navigable_area_m2)
        saved = json.loads((run / "config.json").read_text())
        assert saved["config"]["house"]["generator_version"] == version
    v1, v2 = (
        ProceduralSimulator(90, assets="primitive", house=HouseConfig(generator_version=v)) for v in (1, 2)
    )
    assert v1.navigable_area_m2 != v2.navigable_area_m2
