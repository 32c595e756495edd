"""The ``fasteqa`` command line: help, one-line errors, config resolution, dry runs, and end-to-end
runs with the real simulator, agent and semantic perception (small camera, short budgets)."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fasteqa import rundir
from fasteqa.cli import build_parser, main, parse_overrides, resolve_config
from fasteqa.errors import ConfigError

CHEAP = [
    "--set",
    "camera.width=160",
    "--set",
    "camera.height=120",
    "--set",
    "agent.max_steps=3",
    "--set",
    "agent.spin_views=2",
]
COMMANDS = [
    ["demo"],
    ["run"],
    ["parse"],
    ["bench", "generate"],
    ["bench", "info"],
    ["bench", "mapping"],
    ["eval"],
    ["report"],
    ["judge"],
    ["merge"],
    ["compare"],
    ["ablate"],
    ["export"],
]


@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_every_command_has_help_with_examples(command, capsys):
    with pytest.raises(SystemExit) as e:
        main([*command, "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and f"fasteqa {' '.join(command)}" in text


@pytest.mark.parametrize(
    "argv, message",
    [
        (["eval", "--benchmark", "x.jsonl"], "required: --out"),
        (["eval", "--benchmark", "missing.jsonl", "--out", "o"], "missing.jsonl"),
        (
            ["eval", "--benchmark", "b.jsonl", "--out", "o", "--preset", "nope"],
            "unknown preset 'nope'; valid: fast-eqa",
        ),
        (
            ["eval", "--benchmark", "b.jsonl", "--out", "o", "--set", "agent.memory.k"],
            "--set needs KEY=VALUE",
        ),
        (
            ["eval", "--benchmark", "b.jsonl", "--out", "o", "--set", "agent.nope=1"],
            "unknown config key 'agent.nope'",
        ),
        (["eval", "--benchmark", "b.jsonl", "--out", "o", "--shard", "3/2"], "shard"),
        (["bench", "info", "broken.jsonl"], "broken.jsonl:2:"),
        (
            ["run", "--scene", "procedural:1", "--question", "q?", "--choices", "a|b", "--answer", "C"],
            "--answer",
        ),
        (["report", "."], "not a run directory"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("b.jsonl").write_text("")
    Path("broken.jsonl").write_text(
        json.dumps(
            {
                "question_id": "a",
                "scene_id": "procedural:1",
                "question": "q?",
                "answer": "x",
                "category": "other",
            }
        )
        + "\n{not json\n"
    )
    with pytest.raises(SystemExit) as e:
        code = main(argv)
        raise SystemExit(code)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("fasteqa: error: ") and err.count("\n") == 1 and message in err, err


def test_keyboard_interrupt_exits_130(monkeypatch, capsys):
    from fasteqa.cli import commands

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "cmd_report", interrupted)
    assert main(["report", "somewhere"]) == 130


def test_config_precedence_preset_file_flags_set(tmp_path):
    cfg = tmp_path / "c.json"
    # The file assigns the roles the lexical backend cannot serve, so --perception lexical is valid.
    others = {r: "semantic" for r in ("room_classifier", "target_relevance", "question_relevance")}
    others.update(room_heatmap="semantic", reasoner="semantic")
    cfg.write_text(json.dumps({"agent": {"memory": {"k": 4, "lam": 0.5}}, "seed": 3, "perception": others}))
    args = build_parser().parse_args(
        [
            "eval",
            "--benchmark",
            "b",
            "--out",
            "o",
            "--preset",
            "k6",
            "--config",
            str(cfg),
            "--policy",
            "fbe",
            "--seed",
            "9",
            "--set",
            "agent.memory.lam=0.9",
            "--perception",
            "lexical",
        ]
    )
    config = resolve_config(args)
    assert config.agent.memory.k == 4 and config.agent.memory.lam == 0.9  # file over preset, --set over file
    assert config.policy == "fbe" and config.seed == 9
    assert config.perception.parser == "lexical" and config.perception.judge == "lexical"
    assert config.perception.reasoner == "semantic"  # assigned explicitly by the file
    assert config.perception.oracle_roles == tuple(others)
    assert parse_overrides(["a.b=[1, 2]", "c=true", "d=gpt-4o"]) == {"a.b": [1, 2], "c": True, "d": "gpt-4o"}
    with pytest.raises(ConfigError, match="perception backend"):
        resolve_config(
            build_parser().parse_args(["eval", "--benchmark", "b", "--out", "o", "--perception", "x"])
        )


def test_perception_flag_serves_every_role_or_names_the_ones_it_cannot():
    def resolve(*extra):
        argv = ["eval", "--benchmark", "b", "--out", "o", *extra]
        return resolve_config(build_parser().parse_args(argv))

    with pytest.raises(
        ConfigError,
        match=r"--perception openai cannot serve the role\(s\) target_relevance, "
        r"room_heatmap: assign each explicitly, e\.g\. --set perception\.target_relevance=hf",
    ):
        resolve("--perception", "openai")
    config = resolve(
        "--perception",
        "openai",
        "--set",
        "perception.target_relevance=hf",
        "--set",
        "perception.room_heatmap=semantic",
    )
    roles = ("parser", "room_classifier", "question_relevance", "reasoner", "judge")
    assert all(getattr(config.perception, r) == "openai" for r in roles)
    assert config.perception.oracle_roles == ("room_heatmap",)  # chosen explicitly, and reported
    from fasteqa.perception.base import ON_DEMAND_ROLES, ROLES

    # the captioner is built (and an oracle role) only when a text-only endpoint reads captions
    semantic = resolve("--perception", "semantic").perception
    assert semantic.captioner == "semantic"
    # ... and the on-demand roles (chooser, detector) only for a policy that calls them
    assert semantic.oracle_roles == tuple(r for r in ROLES if r not in ("captioner", *ON_DEMAND_ROLES))


def test_parse_prints_targets_rooms_and_type(capsys):
    assert main(["parse", "How many chairs are in the kitchen?", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["question_type"] == "count" and out["rooms"] == ["kitchen"]
    assert out["targets"][0]["name"] == "chair"


def _generate(path: Path, houses: int = 1, per_house: int = 3) -> Path:
    assert (
        main(
            [
                "bench",
                "generate",
                "--houses",
                str(houses),
                "--seed",
                "0",
                "--per-house",
                str(per_house),
                "--out",
                str(path),
                "--quiet",
            ]
        )
        == 0
    )
    return path


def test_eval_dry_run_then_run_then_report(tmp_path, capsys):
    bench = _generate(tmp_path / "b.jsonl")
    out = tmp_path / "run"
    assert (
        main(["eval", "--benchmark", str(bench), "--out", str(out), "--dry-run", "--trials", "2", *CHEAP])
        == 0
    )
    text = capsys.readouterr().out
    assert "3 questions, 3 selected, 6 episodes (0 already" in text and not out.exists()
    assert (
        main(["eval", "--benchmark", str(bench), "--out", str(out), "--limit", "2", "--quiet", *CHEAP]) == 0
    )
    assert "report:" in capsys.readouterr().out
    rows = rundir.read_results(out / "results.jsonl")
    assert [r["error"] for r in rows] == [None, None]
    assert all(r["max_steps"] == 3 and r["steps"] <= 3 and r["frames"] >= 2 for r in rows)
    assert all((out / r["episode_dir"] / "episode.html").exists() for r in rows)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["config"]["camera"]["width"] == 160 and cfg["prompt_hashes"]
    # Another configuration into the same directory is refused; the same one resumes.
    assert main(["eval", "--benchmark", str(bench), "--out", str(out), "--quiet"]) == 2
    assert "different configuration (config.agent.max_steps: saved 3, now None" in capsys.readouterr().err
    assert main(["eval", "--benchmark", str(bench), "--out", str(out), "--dry-run", *CHEAP]) == 0
    assert "(2 already in" in capsys.readouterr().out
    (out / "report.html").unlink()
    assert main(["report", str(out), "--episodes", "--quiet"]) == 0
    assert (out / "report.html").exists()


def test_run_answers_one_question(tmp_path, capsys):
    out = tmp_path / "one"
    assert (
        main(
            [
                "run",
                "--scene",
                "procedural:2",
                "--question",
                "Where is the sofa?",
                "--choices",
                "kitchen|living room|bedroom|bathroom",
                "--answer",
                "B",
                "--out",
                str(out),
                "--quiet",
                *CHEAP,
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "answer: " in text and "report: " in text
    row = rundir.read_results(out / "results.jsonl")[0]
    assert row["question"] == "Where is the sofa?" and row["correct"] in (True, False)


def test_demo_small_runs_with_learned_perception_and_no_oracle_role(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--questions", "2", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert text.count("    answer ") == 2 and "success rate" in text
    assert (out / "report.html").exists() and (out / "benchmark.jsonl").exists()
    rows = rundir.read_results(out / "results.jsonl")
    assert len({r["category"] for r in rows}) == 2  # different categories
    assert [r["error"] for r in rows] == [None, None]
    # The learned backend reads pixels only: no oracle role anywhere a number is reported.
    assert all(r["oracle_roles"] == [] for r in rows)
    assert json.loads((out / "summary.json").read_text())["oracle_roles"] == []
    assert "ORACLE" not in text and "no oracle role" in text
    assert "ORACLE RUN" not in (out / "report.html").read_text()
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["perception"]["reasoner"] == "learned"


def test_demo_small_with_the_oracle(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--questions", "2", "--quiet", "--perception", "semantic"]) == 0
    text = capsys.readouterr().out
    assert text.count("    answer ") == 2 and "success rate" in text
    rows = rundir.read_results(out / "results.jsonl")
    # Its open answer is scored by the lexical judge: a "lexical match", never called LLM-Match.
    assert any(r["choices"] is None and r["judge"]["kind"] == "lexical" for r in rows)
    # The demo's state question: the living room is reached and the TV seen before the budget ends.
    tv = next(r for r in rows if r["question"] == "Was the TV in the living room left on or off?")
    assert tv["prediction"] == tv["answer"] == "off" and tv["first_evidence_step"] is not None
    assert "lexical match" in text and "LLM-Match" not in text
    assert "LLM-Match" not in (out / "report.html").read_text()
    # On the semantic backend: an oracle run, said in every place a number is reported.
    from fasteqa.perception.base import ON_DEMAND_ROLES, ROLES

    # No role reads captions: no captioner; fast-eqa calls neither chooser nor detector.
    roles = [r for r in ROLES if r not in ("captioner", *ON_DEMAND_ROLES)]
    assert all(r["oracle_roles"] == roles for r in rows)
    assert json.loads((out / "summary.json").read_text())["oracle_roles"] == roles
    assert json.loads((out / "config.json").read_text())["oracle_roles"] == roles
    assert "ORACLE RUN: ground truth served parser, room_classifier" in text
    assert "id='oracle-badge' class='badge bad'>ORACLE RUN" in (out / "report.html").read_text()


def _cli(out: Path, bench: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "fasteqa.cli", "eval", "--benchmark", str(bench), "--out", str(out), *CHEAP]
    return subprocess.Popen(
        cmd,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


@pytest.mark.slow
def test_kill9_real_eval_and_rerun_gives_the_same_summary(tmp_path):
    """Acceptance with the real CLI, simulator, agent and semantic perception."""
    bench = _generate(tmp_path / "b.jsonl", houses=1, per_house=4)
    ref = _cli(tmp_path / "ref", bench)
    t0 = time.monotonic()
    assert ref.wait(timeout=240) == 0, ref.stderr.read().decode()
    duration = time.monotonic() - t0
    run = tmp_path / "killed"
    p = _cli(run, bench)
    time.sleep(random.uniform(0.4, 0.8) * duration)  # somewhere in the middle of the episodes
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    before = len(rundir.read_results(run / "results.jsonl")) if (run / "results.jsonl").exists() else 0
    final = _cli(run, bench)
    assert final.wait(timeout=240) == 0, final.stderr.read().decode()
    rows = rundir.read_results(run / "results.jsonl")
    keys = [rundir.row_key(r) for r in rows]
    assert len(keys) == len(set(keys)) == 4, (before, keys)
    volatile = ("mean_step_time_s", "step_time_s", "step_time_breakdown_s")
    s_ref = json.loads((tmp_path / "ref" / "summary.json").read_text())
    s_run = json.loads((run / "summary.json").read_text())
    assert {k: v for k, v in s_run.items() if k not in volatile} == {
        k: v for k, v in s_ref.items() if k not in volatile
    }


def test_bench_mapping_writes_json_and_maps(tmp_path, capsys):
    import numpy as np
    from synthetic_scenes import camera_pose, grid_house, intrinsics

    scene = grid_house(2, 1, room_size_m=4.0, furniture=False)
    K = intrinsics(80, 60)
    poses = [camera_pose(2.0, 2.0, yaw) for yaw in np.linspace(0, 2 * np.pi, 4, endpoint=False)]
    depth = np.stack([scene.render_depth(T, K, 60, 80) for T in poses]).astype(np.float32)
    np.savez(tmp_path / "frames.npz", depth=depth, K=K, T_world_camera=np.stack(poses), bounds=scene.bounds)
    out = tmp_path / "m.json"
    assert (
        main(["bench", "mapping", "--frames", str(tmp_path / "frames.npz"), "--out", str(out), "--quiet"])
        == 0
    )
    assert "frames 4" in capsys.readouterr().out
    result = json.loads(out.read_text())
    assert len(result["integrate_ms"]) == 4 and (tmp_path / "m.npz").exists()


def test_log_level_and_run_log(tmp_path, capsys, monkeypatch):
    import logging

    from fasteqa.cli import commands

    argv = ["run", "--scene", "procedural:2", "--question", "Where is the sofa?"]
    argv += ["--choices", "kitchen|bedroom", "--quiet", *CHEAP]
    handlers = list(logging.getLogger("fasteqa").handlers)
    assert main([*argv, "--out", str(tmp_path / "quiet")]) == 0
    assert "fasteqa." not in capsys.readouterr().err  # default level: warning
    text = (tmp_path / "quiet" / "run.log").read_text()
    assert "INFO fasteqa.cli.logs: fasteqa " in text and "fasteqa run --scene procedural:2" in text
    assert "run [1/1] question: " in text and "answer: " in text  # logged even with --quiet
    assert "DEBUG" not in text

    resolve = commands.resolve_config

    def resolve_and_log(args):
        logging.getLogger("fasteqa.perception.openai.backend").debug("openai reasoner: 12+3 tokens")
        return resolve(args)

    monkeypatch.setattr(commands, "resolve_config", resolve_and_log)
    assert main(["--log-level", "debug", *argv, "--out", str(tmp_path / "debug")]) == 0
    err = capsys.readouterr().err
    assert "debug fasteqa.perception.openai.backend: openai reasoner: 12+3 tokens" in err
    assert "info fasteqa.progress: run [1/1] question: " in err
    text = (tmp_path / "debug" / "run.log").read_text()
    assert "DEBUG fasteqa.progress" not in text and "INFO fasteqa.progress: run [1/1]" in text
    assert logging.getLogger("fasteqa").handlers == handlers  # main() leaves logging as it found it


@pytest.mark.slow
def test_worker_processes_log_where_the_parent_does(tmp_path):
    """With --workers 2 the workers' debug lines reach stderr and run.log, marked with their pid."""
    bench = _generate(tmp_path / "b.jsonl", houses=1, per_house=2)
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "fasteqa.cli", "--log-level", "debug", "eval", "--benchmark", str(bench)]
    cmd += ["--out", str(out), "--workers", "2", "--quiet", *CHEAP]
    done = subprocess.run(
        cmd, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    log_lines = (out / "run.log").read_text().splitlines()
    lines = [ln for ln in log_lines if "fasteqa.runner.worker [worker " in ln]
    assert len(lines) == 2 and all(" steps, " in ln for ln in lines)  # one per episode
    worker_pid = re.search(r"\(process (\d+)\)", lines[0]).group(1)
    assert f"[worker {worker_pid}]" in lines[0]  # logged by the worker process itself
    assert "debug fasteqa.runner.worker" not in done.stderr  # workers use their own stderr format
    assert "DEBUG fasteqa.runner.worker [worker " in done.stderr


def test_choices_come_from_the_family_functions(capsys):
    from fasteqa.agent.registry import POLICIES, PRESETS
    from fasteqa.cli.choices import compact_names

    assert compact_names(["a", "k1", "k2", "k3", "b1", "b2"]) == "a, k1..k3, b1, b2"
    assert compact_names(["x", *(f"dev-{c}" for c in "abcdefgh"), "y"]) == "x, dev-* (8), y"
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())  # independent of where the help wraps
    assert "{" + ",".join(POLICIES.names()) + "}" in text
    names = compact_names(PRESETS.names())
    assert names.endswith(
        "k1..k6, lam0.5, lam0.6, fast-eqa-budget1.5, fbe-budget1.5, fast-eqa-budget2, fbe-budget2, "
        "reference, dev-* (29)"
    )
    assert "reference, dev-* (29) (default:" in text


def test_python_dash_m_fasteqa_is_the_command():
    argv = [sys.executable, "-m", "fasteqa", "--version"]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "fasteqa" in out.stdout + out.stderr
