"""Extending fasteqa is one module plus one registry call per member (docs/extending.md): a toy
simulator, perception backend, policy and benchmark kind, each defined in its own module here and
named in $FASTEQA_PLUGINS, run end to end by ``fasteqa eval`` in a fresh process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fasteqa.rundir import episode_dir_name

HERE = Path(__file__).parent
PLUGINS = "toy_world,toy_perception,toy_policy,toy_questions"


def fasteqa(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, FASTEQA_PLUGINS=PLUGINS)
    # Absolute entries: the command runs in another directory.
    inherited = [os.path.abspath(p) for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), *inherited])
    return subprocess.run(
        [sys.executable, "-m", "fasteqa.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.slow
def test_toy_members_run_through_fasteqa_eval(tmp_path):
    bench = tmp_path / "toy.txt"
    bench.write_text(
        "toyworld:abc|Where is the sofa?|living room;kitchen;bedroom;bathroom|A\n"
        "toyworld:abcd|Is there a bed?|yes;no|B\n",
        encoding="utf-8",
    )
    info = fasteqa("bench", "info", f"toyq:{bench}", "--json", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["n_questions"] == 2

    help_text = fasteqa("eval", "--help", cwd=tmp_path).stdout
    assert "turn-and-step" in help_text and "toyq:TXT" in help_text  # choices come from the registries

    out = tmp_path / "run"
    args = ["eval", "--benchmark", f"toyq:{bench}", "--out", str(out), "--policy", "turn-and-step"]
    args += ["--set", "perception.reasoner=first-option", "--set", "camera.width=160"]
    args += ["--set", "camera.height=120", "--set", "agent.max_steps=6", "-q"]
    run = fasteqa(*args, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert [r["error"] for r in rows] == [None, None]
    assert {r["simulator"] for r in rows} == {"toyworld"}  # the benchmark kind's own simulator
    assert [r["prediction"] for r in rows] == ["A", "A"]  # the toy reasoner
    assert [r["correct"] for r in rows] == [True, False]
    for r in rows:
        assert 1 <= r["steps"] <= 6
    episode = json.loads((out / "episodes" / episode_dir_name("toyq-1", 0) / "episode.json").read_text())
    kinds = {s["step_type"] for s in episode["steps"]}
    assert kinds & {"toy-turn", "toy-step"}  # the toy policy drove the episode
    assert episode["scene"]["scene_id"] == "toyworld:abc"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success_rate"] == 50.0


@pytest.mark.slow
def test_an_unknown_member_is_one_clear_error(tmp_path):
    run = fasteqa("eval", "--benchmark", "nope:x.txt", "--out", str(tmp_path / "r"), cwd=tmp_path)
    assert run.returncode == 2
    assert "nope" in run.stderr and "toyq" in run.stderr  # the registered kinds are listed
