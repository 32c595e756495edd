"""``fasteqa eval`` / ``fasteqa run`` on HM3D scenes through the habitat-sim backend, end to end,
with the TEST DOUBLE of habitat_sim (tests/sim/fake_habitat_sim.py) in place of the real module,
a tiny HM-EQA question file with its init poses and a fake HM3D folder laid out as the double
expects: a house with two ground-floor rooms and an upper storey. Also the error cases: the wrong
simulator, a missing HM3D folder or scene, no habitat-sim, questions without a start pose, and a
resume with another simulator."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fasteqa import rundir
from fasteqa.bench import load_benchmark
from fasteqa.cli import main
from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.evaluate import EvalOptions, run_config, run_evaluation
from fasteqa.runner.simulators import SimulatorChoice, resolve_simulator
from fasteqa.sim.habitat_frames import habitat_start_to_pose

TESTS = Path(__file__).resolve().parent
FAKE_PATH = TESTS / "sim" / "fake_habitat_sim.py"
SCENE = "00001-EvalScene01"
CHEAP = [
    "--set",
    "camera.width=128",
    "--set",
    "camera.height=96",
    "--set",
    "agent.max_steps=2",
    "--set",
    "agent.spin_views=3",
    "--perception",
    "semantic",
    "--quiet",
]
GROUND, UPPER = 0.0, 3.0  # habitat y of the two storeys' floors


def _load_fake():
    spec = importlib.util.spec_from_file_location("fake_habitat_sim", FAKE_PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _box(lo, hi, sid, color=(150, 150, 150)):
    return {"min": list(lo), "max": list(hi), "semantic_id": sid, "color": list(color)}


def _walls(y0, y1, sid):  # a 4 x 4 m room, x 0..4, z -4..0 (habitat), walls 0.2 m thick
    return [
        _box((-0.2, y0, -4.2), (0.0, y1, 0.2), sid),
        _box((-0.2, y0, -4.2), (4.0, y1, -4.0), sid),
        _box((-0.2, y0, 0.0), (4.0, y1, 0.2), sid),
    ]


# Habitat coordinates (y up). Ground floor: room A (x 0..4) with a sofa against its north wall,
# room B (x 4.1..8) with a bed, a door between them; upper storey (floor at y 3.0): a room with a
# toilet. Our frame: x = x_h, y = -z_h, z = y_h.
BOXES = [
    _box((-0.5, -0.1, -4.5), (8.5, GROUND, 0.5), 2),  # ground floor slab
    _box((-0.5, 2.7, -4.5), (8.5, UPPER, 0.5), 2),  # ceiling = upper floor slab
    _box((-0.5, 5.7, -4.5), (8.5, 5.8, 0.5), 3),  # upper ceiling
    *_walls(GROUND, 2.7, 1),
    _box((4.0, GROUND, -4.2), (8.2, 2.7, -4.0), 1),
    _box((4.0, GROUND, 0.0), (8.2, 2.7, 0.2), 1),
    _box((8.0, GROUND, -4.2), (8.2, 2.7, 0.2), 1),
    _box((4.0, GROUND, -4.0), (4.1, 2.7, -2.5), 1),  # interior wall north of the door
    _box((4.0, GROUND, -1.5), (4.1, 2.7, 0.0), 1),  # interior wall south of the door
    *_walls(UPPER, 5.7, 1),
    _box((4.0, UPPER, -4.2), (4.2, 5.7, 0.2), 1),  # upper east wall
    _box((1.0, GROUND, -3.9), (3.0, 0.8, -3.3), 4, (200, 40, 40)),  # sofa (A)
    _box((7.0, GROUND, -4.0), (8.0, 0.6, -2.0), 5, (40, 40, 200)),  # bed (B)
    _box((3.0, UPPER, -2.2), (3.5, UPPER + 0.45, -1.8), 9, (250, 250, 250)),  # toilet (upper)
]
WALKABLE = [  # x0, z0, x1, z1, y
    [0.2, -3.1, 3.8, -0.2, GROUND],
    [3.8, -2.3, 4.3, -1.7, GROUND],
    [4.3, -3.8, 6.8, -0.2, GROUND],
    [0.2, -3.8, 2.8, -0.2, UPPER],
]
SEMANTIC_TXT = """HM3D Semantic Annotations
1,AAAAAA,"wall",0
2,BBBBBB,"floor",-1
3,CCCCCC,"ceiling",-1
4,DDDDDD,"sofa",0
5,EEEEEE,"bed",1
9,123456,"toilet",2
"""
HMEQA_CSV = f"""scene,floor,question,choices,question_formatted,answer,label
{SCENE},0,Is there a sofa in the house?,"['Yes', 'No']",Is there a sofa? A) Yes B) No,A,existence
{SCENE},1,Is there a toilet in the house?,"['Yes', 'No']",Is there a toilet? A) Yes B) No,A,existence
"""
# Ground: at (2, 0, -2) facing habitat -z (init_angle 0): our (2, 2), yaw π/2, facing the sofa.
# Upper: at (1, 3, -2) turned 3π/2 about +y: facing habitat +x, our (1, 2), yaw 0, facing the toilet.
POSES_CSV = f"""scene_floor,init_x,init_y,init_z,init_angle
{SCENE}_0,2.0,0.0,-2.0,0.0
{SCENE}_1,1.0,3.0,-2.0,{3 * math.pi / 2!r}
"""
EXPECTED_START = {"hm-eqa-0000": (2.0, 2.0, math.pi / 2), "hm-eqa-0001": (1.0, 2.0, 0.0)}
SOFA_ID, BED_ID, TOILET_ID = 5, 6, 10  # instance ids: habitat semantic id + 1


def _write_hm3d(root: Path) -> Path:
    d = root / "train" / SCENE
    d.mkdir(parents=True)
    sid = SCENE.split("-")[1]
    (d / f"{sid}.basis.glb").write_text(json.dumps({"boxes": BOXES}))
    (d / f"{sid}.basis.navmesh").write_text(json.dumps({"walkable": WALKABLE}))
    (d / f"{sid}.semantic.glb").write_text("test double")
    (d / f"{sid}.semantic.txt").write_text(SEMANTIC_TXT)
    (root / "hm3d_annotated_basis.scene_dataset_config.json").write_text("{}")
    return root


@pytest.fixture
def data(tmp_path):
    hm3d = _write_hm3d(tmp_path / "hm3d")
    bench = tmp_path / "hm-eqa"
    bench.mkdir()
    (bench / "questions.csv").write_text(HMEQA_CSV)
    (bench / "scene_init_poses.csv").write_text(POSES_CSV)
    return {"hm3d": hm3d, "spec": f"hm-eqa:{bench / 'questions.csv'}", "tmp": tmp_path}


@pytest.fixture
def fake(monkeypatch):
    """The habitat_sim test double in sys.modules; counts the simulators it builds."""
    mod = _load_fake()
    built = []

    class CountingSimulator(mod.Simulator):
        def __init__(self, cfg):
            super().__init__(cfg)
            built.append(cfg.sim_cfg.scene_id)

    monkeypatch.setattr(mod, "Simulator", CountingSimulator)
    monkeypatch.setitem(sys.modules, "habitat_sim", mod)
    monkeypatch.delenv("FASTEQA_HM3D_ROOT", raising=False)
    mod.built = built
    return mod


def _eval(data, out, *extra):
    return main(["eval", "--benchmark", data["spec"], "--out", str(out), *extra, *CHEAP])


@pytest.mark.slow
def test_hm_eqa_eval_end_to_end_on_two_storeys(data, fake, capsys):
    out = data["tmp"] / "run"
    assert _eval(data, out, "--sim", "habitat", "--hm3d-root", str(data["hm3d"])) == 0
    rows = {r["question_id"]: r for r in rundir.read_results(out / "results.jsonl")}
    assert sorted(rows) == ["hm-eqa-0000", "hm-eqa-0001"]
    assert [r["error"] for r in rows.values()] == [None, None]
    assert fake.built == [str(data["hm3d"] / "train" / SCENE / "EvalScene01.basis.glb")]  # cached
    questions = {q.question_id: q for q in load_benchmark(data["spec"])}
    for qid, row in rows.items():
        expected = habitat_start_to_pose(questions[qid].habitat_start)
        assert (expected.x, expected.y, expected.yaw_rad) == pytest.approx(EXPECTED_START[qid], abs=1e-9)
        start = row["start_pose"]
        assert (start["x"], start["y"], start["yaw"]) == pytest.approx(EXPECTED_START[qid], abs=1e-4)
        steps = json.loads((out / row["episode_dir"] / "episode.json").read_text())["steps"]
        assert steps[0]["pose"] == pytest.approx(list(EXPECTED_START[qid]), abs=2e-3)
        assert row["simulator"] == "habitat" and row["scene_id"] == SCENE
        assert "report_error" not in row and (out / row["episode_dir"] / "episode.html").is_file()
        assert row["prediction"] == "A" and row["correct"] is True  # the target is in view at the start
        seen = {o for s in steps for o in s["visible_objects"]}
        if qid == "hm-eqa-0000":  # ground floor: the sofa, never the toilet upstairs
            assert row["floor_height_m"] == pytest.approx(GROUND)
            assert SOFA_ID in seen and TOILET_ID not in seen
        else:  # upper storey: only the toilet
            assert row["floor_height_m"] == pytest.approx(UPPER)
            # Only upstairs objects; the correct answer shows the toilet reached the memory.
            assert seen <= {TOILET_ID}
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["simulator"] == "habitat" and cfg["hm3d_root"] == str(data["hm3d"].resolve())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_episodes"] == 2 and summary["success_rate"] == 100.0
    assert "success rate 100.0" in capsys.readouterr().out

    # Resume: the HM3D folder may move; a resume with another simulator is refused.
    moved = data["tmp"] / "moved"
    shutil.copytree(data["hm3d"], moved)
    assert _eval(data, out, "--hm3d-root", str(moved)) == 0  # habitat is the default for hm-eqa
    assert len(rundir.read_results(out / "results.jsonl")) == 2
    config = FastEQAConfig.from_dict(cfg["config"])
    with pytest.raises(ConfigError, match="simulator: saved 'habitat', now 'procedural'"):
        run_evaluation(data["spec"], out, config, EvalOptions(), simulator=SimulatorChoice("procedural"))


def test_question_without_start_pose_is_an_error_row_and_the_run_goes_on(data, fake):
    questions = load_benchmark(data["spec"])
    no_start = dataclasses.replace(questions[0], question_id="hm-eqa-nostart", habitat_start=None)
    config = FastEQAConfig().with_overrides(
        {"camera.width": 96, "camera.height": 72, "agent.max_steps": 1, "agent.spin_views": 2}
    )
    sim = SimulatorChoice("habitat", str(data["hm3d"]))
    both = [no_start, questions[1]]
    out = run_evaluation(
        data["spec"], data["tmp"] / "r", config, EvalOptions(record=False), questions=both, simulator=sim
    )
    rows = {r["question_id"]: r for r in out.rows}
    assert "has no start pose" in rows["hm-eqa-nostart"]["error"]
    assert rows["hm-eqa-nostart"]["correct"] is False and rows["hm-eqa-nostart"]["stop_reason"] == "error"
    assert rows["hm-eqa-0001"]["error"] is None and rows["hm-eqa-0001"]["prediction"] == "A"


def test_open_eqa_without_start_poses_says_so(data, fake, capsys):
    path = data["tmp"] / "open-eqa.json"
    item = {
        "question_id": "oq-1",
        "question": "What is in the bedroom?",
        "answer": "a bed",
        "category": "object recognition",
        "episode_history": "hm3d-v0/000-hm3d-EvalScene01",
    }
    path.write_text(json.dumps([item]))
    out = data["tmp"] / "oq"
    argv = ["eval", "--benchmark", f"open-eqa:{path}", "--out", str(out), "--hm3d-root", str(data["hm3d"])]
    assert main([*argv, *CHEAP]) == 1  # the episode ended in error
    (row,) = rundir.read_results(out / "results.jsonl")
    assert "has no start pose" in row["error"] and "a-eqa" in row["error"]
    assert fake.built == []  # refused before any scene was loaded


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--sim", "procedural"], "cannot load: pass --sim habitat --hm3d-root DIR"),
        ([], "pass --hm3d-root DIR or set FASTEQA_HM3D_ROOT"),
        (["--hm3d-root", "{tmp}/nowhere"], "nowhere (--hm3d-root) is not a directory"),
        (["--hm3d-root", "{tmp}"], "HM3D scene '00001-EvalScene01' not found under"),
    ],
)
def test_bad_simulator_setup_is_one_line(data, fake, capsys, flags, message):
    flags = [f.format(tmp=data["tmp"]) for f in flags]
    assert _eval(data, data["tmp"] / "bad", *flags) == 2
    err = capsys.readouterr().err
    assert err.startswith("fasteqa: error: ") and message in err and err.count("\n") == 1
    assert not (data["tmp"] / "bad").exists()


def test_missing_habitat_sim_and_procedural_mismatch(data, monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "habitat_sim", None)
    assert _eval(data, tmp_path / "a", "--hm3d-root", str(data["hm3d"])) == 2
    assert "conda install habitat-sim" in capsys.readouterr().err
    bench = tmp_path / "b.jsonl"
    bench.write_text("")
    assert main(["eval", "--benchmark", str(bench), "--out", str(tmp_path / "b"), "--sim", "habitat"]) == 2
    assert "--sim habitat cannot load it" in capsys.readouterr().err
    assert main(["run", "--scene", "procedural:1", "--question", "q?", "--hm3d-root", "x"]) == 2
    assert "--hm3d-root is only used with --sim habitat" in capsys.readouterr().err


def test_resolve_simulator_defaults_and_old_run_configs(tmp_path):
    assert resolve_simulator("procedural") == SimulatorChoice("procedural")
    env = {"FASTEQA_HM3D_ROOT": str(tmp_path)}
    for kind in ("hm-eqa", "mt-hm3d", "express", "a-eqa", "open-eqa"):
        assert resolve_simulator(kind, environ=env) == SimulatorChoice("habitat", str(tmp_path.resolve()))
    assert SimulatorChoice("habitat", "/r").scene_spec("hm3d/train/00006-X") == "habitat:hm3d/train/00006-X"
    assert SimulatorChoice("habitat", "/r").scene_spec("habitat:00006-X") == "habitat:00006-X"
    with pytest.raises(ConfigError, match="unknown simulator 'isaac'"):
        SimulatorChoice("isaac")
    # A config.json written before the simulator was recorded is a procedural run.
    config = FastEQAConfig()
    old = {k: v for k, v in json.loads(json.dumps(run_config("b", config))).items() if k != "simulator"}
    assert rundir.identity_difference(old, run_config("b", config)) is None
    habitat = run_config("b", config, SimulatorChoice("habitat", "/r"))
    assert rundir.identity_difference(old, habitat) == "simulator: saved 'procedural', now 'habitat'"


@pytest.mark.slow
def test_run_command_in_a_subprocess_with_habitat_sim_on_pythonpath(data, tmp_path):
    """``fasteqa run --scene habitat:SCENE``: the double as a ``habitat_sim`` package on PYTHONPATH,
    the HM3D folder from $FASTEQA_HM3D_ROOT, the start from --start on the main storey."""
    pkg = tmp_path / "site" / "habitat_sim"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(
        "import importlib.util, sys\n"
        f"_spec = importlib.util.spec_from_file_location('fake_habitat_sim', {str(FAKE_PATH)!r})\n"
        "_mod = importlib.util.module_from_spec(_spec)\n"
        "_spec.loader.exec_module(_mod)\n"
        "sys.modules['habitat_sim'] = _mod\n"
    )
    env = {
        **os.environ,
        "PYTHONPATH": str(tmp_path / "site"),
        "FASTEQA_HM3D_ROOT": str(data["hm3d"]),
        "OPENBLAS_NUM_THREADS": "1",
    }
    out = tmp_path / "one"
    cmd = [
        sys.executable,
        "-m",
        "fasteqa.cli",
        "run",
        "--scene",
        f"habitat:{SCENE}",
        "--question",
        "Is there a sofa?",
        "--choices",
        "Yes|No",
        "--answer",
        "A",
        "--start",
        "2.0,2.0,1.5707963",
        "--out",
        str(out),
        *CHEAP,
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "answer: A  (correct)" in proc.stdout
    (row,) = rundir.read_results(out / "results.jsonl")
    assert row["scene_id"] == f"habitat:{SCENE}" and row["simulator"] == "habitat"
    assert row["floor_height_m"] == pytest.approx(GROUND)  # the storey with the most floor
    assert (row["start_pose"]["x"], row["start_pose"]["y"]) == pytest.approx((2.0, 2.0), abs=1e-4)
    assert json.loads((out / "config.json").read_text())["simulator"] == "habitat"
