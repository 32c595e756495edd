"""tools/trajectory_digest.py: fingerprints of a real (tiny) run, compared with themselves and
with a run whose trajectory was altered."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from fasteqa.bench.procedural.generator import generate_benchmark, write_jsonl
from fasteqa.cli import main

TOOL = Path(__file__).resolve().parents[1] / "tools" / "trajectory_digest.py"
CHEAP = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=3"]


def _tool():
    spec = importlib.util.spec_from_file_location("trajectory_digest", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_digest_finds_every_episode_and_flags_a_changed_step(tmp_path, capsys):
    bench = tmp_path / "b.jsonl"
    write_jsonl(generate_benchmark([3], per_house=2, rng_seed=0), bench)
    run = tmp_path / "run"
    argv = ["eval", "--benchmark", str(bench), "--out", str(run), "--quiet", "--trials", "2", *CHEAP]
    assert main(argv) == 0
    tool = _tool()
    prints = tool.run_fingerprints(run)
    assert len(prints) == 4 and all(name.endswith(("/t0", "/t1")) for name in prints)

    base = tmp_path / "base.json"
    assert tool.main([str(run), "--out", str(base)]) == 0
    assert tool.main([str(run), "--compare", str(base)]) == 0
    assert "4 of 4 shared episodes identical" in capsys.readouterr().out

    # Move the agent in one recorded step: that episode, and only it, differs at that step.
    episode = sorted((run / "episodes").glob("*/t0/episode.json"))[0]
    doc = json.loads(episode.read_text(encoding="utf-8"))
    doc["steps"][1]["view_pose"][0] += 0.5
    episode.write_text(json.dumps(doc), encoding="utf-8")
    assert tool.main([str(run), "--compare", str(base)]) == 1
    out = capsys.readouterr().out
    assert "3 of 4 shared episodes identical" in out and "step 1:" in out
