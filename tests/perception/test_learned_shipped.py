"""The shipped learned model: it loads, passes thresholds on fixed held-out views, serves every
role by the perception contract without reading ground truth, and runs the CLI and an evaluation
with no oracle role."""

from __future__ import annotations

import json
import math

from fasteqa.perception.learned.labels import OBJECT_CLASSES


def test_the_shipped_model_loads_and_matches_its_card():
    from fasteqa.perception.learned.inference import LearnedModel, default_model_path

    model = LearnedModel()
    assert model.path == default_model_path()
    assert model.path.stat().st_size <= 10 * 1024 * 1024
    assert model.classes["category"][1:] == OBJECT_CLASSES


def test_the_shipped_model_passes_thresholds_on_fixed_held_out_views():
    from fasteqa.runner.perception_views import evaluate_perception

    m = evaluate_perception("default", [30500, 30501], 12, 1, 1, lambda s: None)
    assert m["views"] == 24
    assert m["room_top1"] >= 0.6
    assert m["presence_f1"] >= 0.6
    assert m["miou"] >= 0.2


def test_the_learned_backend_conforms_and_is_not_an_oracle():
    from fasteqa.perception.base import ROLES
    from fasteqa.perception.check import check_perception
    from fasteqa.perception.learned.backend import LearnedBackend
    from fasteqa.perception.registry import BACKENDS
    from fasteqa.sim.procedural import ProceduralSimulator

    assert BACKENDS.get("learned").oracle is False
    assert check_perception(LearnedBackend()) == ROLES
    with ProceduralSimulator(3) as sim:
        first = sim.reset()
        observations = [first.downsampled(4), sim.observe()]
        check_perception(LearnedBackend(), observations=observations, metadata=sim.metadata)


def test_the_learned_backend_reads_no_ground_truth():
    """Its answers do not change when the scene tables it is handed are emptied."""
    import dataclasses

    from fasteqa.perception.learned.backend import LearnedBackend
    from fasteqa.sim.procedural import ProceduralSimulator

    with ProceduralSimulator(4) as sim:
        obs = [sim.reset()] + [sim.turn(math.pi / 3) for _ in range(5)]
        metadata = sim.metadata
    captions = []
    for meta in (metadata, dataclasses.replace(metadata, objects=(), rooms=())):
        backend = LearnedBackend()
        backend.bind_scene(meta)
        captions.append([backend.caption(o) for o in obs])
    assert captions[0] == captions[1]
    stripped = [dataclasses.replace(o, instance=None, semantic=None, room=None) for o in obs]
    backend = LearnedBackend()
    backend.bind_scene(metadata)
    assert [backend.caption(o) for o in stripped] == captions[0]


def test_perception_evaluate_prints_the_documented_json(tmp_path, capsys):
    from fasteqa.cli import main

    sheet = tmp_path / "sheet.html"
    args = ["perception", "evaluate", "--houses", "1", "--seed", "30600", "--views", "4", "--workers", "1"]
    assert main([*args, "--json", "--quiet", "--sheet", str(sheet)]) == 0
    m = json.loads(capsys.readouterr().out)
    for key in ("room_top1", "presence_f1", "color_accuracy", "state_accuracy", "miou"):
        assert 0.0 <= m[key] <= 1.0
    assert m["views"] == 4 and m["ms_per_view"] > 0
    assert sheet.read_text().count("<img") == 4 * 5
    assert main(["perception", "evaluate", "--houses", "0", "--quiet"]) == 2
    assert main(["perception", "evaluate", str(tmp_path / "nothing.onnx"), "--houses", "1"]) == 2
    assert "not found" in capsys.readouterr().err


def test_eval_with_learned_perception_has_no_oracle_role(tmp_path, capsys):
    from fasteqa import rundir
    from fasteqa.cli import main

    bench = tmp_path / "b.jsonl"
    assert main(["bench", "generate", "--houses", "1", "--seed", "30700", "--per-house", "2",
                 "--out", str(bench), "--quiet"]) == 0  # fmt: skip
    out = tmp_path / "run"
    run = ["eval", "--benchmark", str(bench), "--out", str(out), "--perception", "learned", "--quiet"]
    assert main([*run, "--set", "agent.max_steps=4"]) == 0
    rows = rundir.read_results(out / "results.jsonl")
    assert len(rows) == 2 and all(r["error"] is None and r["oracle_roles"] == [] for r in rows)
    assert all(r["prediction"] for r in rows)
    assert "no oracle role" in capsys.readouterr().out
