"""Loaders: small fixtures in each real format, broken fixtures, and the real files when present."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fasteqa.bench import load_benchmark, parse_spec
from fasteqa.errors import ConfigError, DataFormatError

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "benchmarks"

HM_HEADER = "scene,floor,question,choices,question_formatted,answer,label\n"
HM_ROWS = (
    "00797-99ML7CGPqsQ,0,Is the lamp on?,\"['Yes, it is on', 'No', 'Maybe', '(Do not choose this option)']\","
    "x,A,state\n"
    "00797-99ML7CGPqsQ,1,Where is the sofa?,\"['Kitchen', 'Living room', 'Bedroom', 'Garage']\","
    "x,b,location\n"
)
POSES = (
    "scene_floor,init_x,init_y,init_z,init_angle\n00797-99ML7CGPqsQ_0,1.0,0.1,-2.0,3.14159265\n"
    "00797-99ML7CGPqsQ_1,2.0,2.9,3.0,0.0\n"
)


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def hm(tmp_path: Path) -> Path:
    write(tmp_path / "scene_init_poses.csv", POSES)
    return write(tmp_path / "questions.csv", HM_HEADER + HM_ROWS)


def test_hm_eqa_fields(hm: Path):
    qs = load_benchmark(f"hm-eqa:{hm}")
    assert [q.question_id for q in qs] == ["hm-eqa-0000", "hm-eqa-0001"]
    q0, q1 = qs
    assert q0.choices == ("Yes, it is on", "No", "Maybe", "(Do not choose this option)")  # comma kept
    assert q0.answer == "A" and q1.answer == "B"
    assert q0.scene_id == "00797-99ML7CGPqsQ" and q0.floor == "0" and q1.floor == "1"
    assert q0.category == "state" and q0.label == "state" and q0.benchmark == "hm-eqa"
    # rotation of pi about habitat's y axis
    w, x, y, z = q0.habitat_start.rotation_wxyz
    assert abs(w) < 1e-6 and x == 0 and abs(y - 1) < 1e-6 and z == 0
    assert q0.habitat_start.position == (1.0, 0.1, -2.0)
    assert q1.habitat_start.rotation_wxyz == (1.0, 0.0, 0.0, 0.0)


def test_hm_eqa_explicit_poses_and_mt_hm3d(tmp_path: Path):
    poses = write(tmp_path / "other_poses.csv", POSES)
    qs_csv = write(tmp_path / "q.csv", HM_HEADER + HM_ROWS)
    assert len(load_benchmark(f"hm-eqa:{qs_csv},{poses}")) == 2
    mt_header = HM_HEADER.strip() + ",source_image\n"
    mt = write(
        tmp_path / "mt.csv",
        mt_header
        + HM_ROWS.replace(",state\n", ",Counting,a.png\n").replace(",location\n", ",Comparison,b.png\n"),
    )
    qs = load_benchmark(f"mt-hm3d:{mt},{poses}")
    assert [(q.category, q.label) for q in qs] == [("count", "Counting"), ("comparison", "Comparison")]
    assert qs[0].question_id == "mt-hm3d-0000" and qs[0].benchmark == "mt-hm3d"
    with pytest.raises(DataFormatError, match=r"q\.csv:1: missing column\(s\) source_image"):
        load_benchmark(f"mt-hm3d:{qs_csv},{poses}")


@pytest.mark.parametrize(
    "rows, match",
    [
        (
            HM_ROWS.replace("\"['Kitchen', 'Living room', 'Bedroom', 'Garage']\"", "\"['Kitchen', 'Liv\""),
            r"questions\.csv:3: choices are not a Python list literal",
        ),
        (HM_ROWS.replace(",b,location", ",E,location"), r"questions\.csv:3: answer 'E' does not name"),
        (
            HM_ROWS.replace("99ML7CGPqsQ,1,Where", "99ML7CGPqsQ,7,Where"),
            r"questions\.csv:3: no initial pose for 00797-99ML7CGPqsQ_7",
        ),
        (HM_ROWS + "a,b\n", r"questions\.csv:4: expected 7 fields, got 2"),
    ],
)
def test_hm_eqa_broken_rows(tmp_path: Path, rows: str, match: str):
    write(tmp_path / "scene_init_poses.csv", POSES)
    q = write(tmp_path / "questions.csv", HM_HEADER + rows)
    with pytest.raises(DataFormatError, match=match):
        load_benchmark(f"hm-eqa:{q}")


def test_hm_eqa_broken_files(tmp_path: Path):
    q = write(tmp_path / "questions.csv", HM_HEADER + HM_ROWS)
    with pytest.raises(DataFormatError, match="init-pose file .* not found"):
        load_benchmark(f"hm-eqa:{q}")
    write(tmp_path / "scene_init_poses.csv", POSES.replace("3.0,0.0", "3.0,abc"))
    with pytest.raises(DataFormatError, match=r"scene_init_poses\.csv:3: init pose is not numeric"):
        load_benchmark(f"hm-eqa:{q}")
    write(tmp_path / "scene_init_poses.csv", POSES)
    bad = write(tmp_path / "nolabel.csv", "scene,floor,question,choices,answer\n")
    with pytest.raises(DataFormatError, match=r"nolabel\.csv:1: missing column\(s\) label"):
        load_benchmark(f"hm-eqa:{bad}")
    with pytest.raises(DataFormatError, match="file not found"):
        load_benchmark(f"hm-eqa:{tmp_path / 'absent.csv'}")


OPEN_ITEMS = [
    {
        "question": "What is on the wall?",
        "answer": "A clock",
        "category": "object recognition",
        "question_id": "q1",
        "episode_history": "hm3d-v0/000-hm3d-BFRyYbPCCPE",
    },
    {
        "question": "Where is the mug?",
        "answer": "On the desk",
        "category": "object localization",
        "question_id": "q2",
        "episode_history": "scannet-v0/002-scannet-scene0709_00",
        "extra_answers": ["desk", "on a table"],
    },
]


def test_open_eqa_and_id_filter(tmp_path: Path):
    f = write(tmp_path / "open.json", json.dumps(OPEN_ITEMS, indent=2))
    qs = load_benchmark(f"open-eqa:{f}")
    assert [(q.question_id, q.category, q.label) for q in qs] == [
        ("q1", "identification", "object recognition"),
        ("q2", "location", "object localization"),
    ]
    assert qs[1].extra_answers == ("desk", "on a table") and qs[0].choices is None
    assert qs[0].scene_id == "hm3d-v0/000-hm3d-BFRyYbPCCPE" and qs[0].benchmark == "open-eqa"
    ids = write(tmp_path / "ids.json", json.dumps(["q2"]))
    assert [q.question_id for q in load_benchmark(f"open-eqa:{f},{ids}")] == ["q2"]
    write(tmp_path / "ids.json", json.dumps(["q2", "q9"]))
    with pytest.raises(DataFormatError, match=r"ids\.json: 1 listed question id\(s\) are not in"):
        load_benchmark(f"open-eqa:{f},{ids}")


def test_open_eqa_broken(tmp_path: Path):
    items = [dict(OPEN_ITEMS[0]), {k: v for k, v in OPEN_ITEMS[1].items() if k != "answer"}]
    f = write(tmp_path / "open.json", json.dumps(items, indent=2))
    line = json.dumps(items, indent=2).splitlines().index("  {", 2) + 1  # where the 2nd item starts
    with pytest.raises(DataFormatError, match=rf"open\.json:{line}: missing key\(s\) answer"):
        load_benchmark(f"open-eqa:{f}")
    write(f, '[\n {"question": "x",\n  "answer": }\n]')
    with pytest.raises(DataFormatError, match=r"open\.json:3: invalid JSON"):
        load_benchmark(f"open-eqa:{f}")
    write(f, json.dumps([OPEN_ITEMS[0], OPEN_ITEMS[0]]))
    with pytest.raises(DataFormatError, match="duplicate question id 'q1'"):
        load_benchmark(f"open-eqa:{f}")


def test_a_eqa(tmp_path: Path):
    item = dict(
        OPEN_ITEMS[0],
        episode_history="00826-BFRyYbPCCPE",
        position=[1.0, 0.1, 2.0],
        rotation=[0.0, 0.0, 1.0, 0.0],
        object_id=None,
        **{"class": None},
    )
    f = write(tmp_path / "aeqa.json", json.dumps([item]))
    (q,) = load_benchmark(f"a-eqa:{f}")
    assert q.scene_id == "00826-BFRyYbPCCPE" and q.habitat_start.rotation_wxyz == (0.0, 0.0, 1.0, 0.0)
    assert q.habitat_start.position == (1.0, 0.1, 2.0) and q.benchmark == "a-eqa"
    write(f, json.dumps([dict(item, rotation=[0.0, 1.0])]))
    with pytest.raises(DataFormatError, match=r"aeqa\.json:1: rotation \(w, x, y, z\) must be a list of 4"):
        load_benchmark(f"a-eqa:{f}")


def test_express(tmp_path: Path):
    item = {
        "episode_id": 12,
        "trajectory_id": 0,
        "scene_id": "hm3d/train/00006-HkseAnWCgqk",
        "type": "counting",
        "question": "How many chairs are there?",
        "answer": "There are four chairs.",
        "start_position": [1, 0, 2],
        "start_rotation": [1, 0, 0, 0],
        "goal_position": [3, 0, 4],
        "goal_rotation": [1, 0, 0, 0],
        "geodesic_distance": 6.5,
        "step_length": 30,
        "actions": {"step_0": {"action": "move_forward", "position": [1, 0, 2], "rotation": [1, 0, 0, 0]}},
    }
    f = write(tmp_path / "express.json", json.dumps([item]))
    (q,) = load_benchmark(f"express:{f}")
    assert (q.question_id, q.scene_id, q.category, q.label) == (
        "12-0",
        "00006-HkseAnWCgqk",
        "count",
        "counting",
    )
    assert q.gt_path_length_m == 6.5 and q.benchmark == "express" and q.choices is None
    write(f, json.dumps([dict(item, geodesic_distance="far")]))
    with pytest.raises(DataFormatError, match=r"express\.json:1: geodesic_distance must be a number"):
        load_benchmark(f"express:{f}")


def test_procedural_jsonl(tmp_path: Path):
    row = {
        "question_id": "p-1",
        "scene_id": "procedural:3",
        "question": "Where is the treadmill?",
        "choices": ["gym", "kitchen", "garage", "bedroom"],
        "answer": "A",
        "category": "location",
        "targets": ["treadmill"],
        "rooms": ["gym"],
        "init_pose": {"x": 1.0, "y": 2.0, "yaw": 0.5},
        "gt_path_length_m": 5.5,
        "evidence": [7],
    }
    open_row = dict(row, question_id="p-2", choices=None, answer="gym")
    f = write(tmp_path / "b.jsonl", json.dumps(row) + "\n\n" + json.dumps(open_row) + "\n")
    a, b = load_benchmark(str(f))
    assert a.init_pose.yaw_rad == 0.5 and a.evidence == (7,) and a.targets == ("treadmill",)
    assert b.choices is None and b.answer == "gym" and not b.is_multiple_choice
    assert load_benchmark(f"procedural:{f}")[0] == a
    write(f, json.dumps(row) + "\n" + json.dumps(dict(row, question_id="p-3", answer="F")) + "\n")
    with pytest.raises(DataFormatError, match=r"b\.jsonl:2: answer 'F'"):
        load_benchmark(str(f))
    write(f, json.dumps(row) + "\n{not json\n")
    with pytest.raises(DataFormatError, match=r"b\.jsonl:2: invalid JSON"):
        load_benchmark(str(f))
    write(f, json.dumps({k: v for k, v in row.items() if k != "scene_id"}) + "\n")
    with pytest.raises(DataFormatError, match=r"b\.jsonl:1: missing key\(s\) scene_id"):
        load_benchmark(str(f))


def test_spec_parsing():
    assert parse_spec("x/y.jsonl") == ("procedural", ["x/y.jsonl"])
    assert parse_spec("hm-eqa:a.csv,b.csv") == ("hm-eqa", ["a.csv", "b.csv"])
    with pytest.raises(ConfigError, match="unknown benchmark kind 'hmeqa'; valid: procedural, hm-eqa"):
        parse_spec("hmeqa:a.csv")
    with pytest.raises(DataFormatError, match="at most 1"):
        load_benchmark("express:a.json,b.json")


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared benchmark files not present")
def test_real_files_load():
    hm = load_benchmark(f"hm-eqa:{SHARED / 'hm-eqa' / 'questions.csv'}")
    assert len(hm) == 500 and len({q.question_id for q in hm}) == 500
    assert all(len(q.choices) == 4 and q.habitat_start is not None for q in hm)
    assert {q.category for q in hm} == {"location", "existence", "state", "identification", "count"}
    assert all(abs(math.hypot(*q.habitat_start.rotation_wxyz) - 1) < 1e-6 for q in hm)
    oe = SHARED / "open-eqa" / "open-eqa-v0.json"
    assert len(load_benchmark(f"open-eqa:{oe}")) == 1636
    assert (
        len(load_benchmark(f"open-eqa:{oe},{SHARED / 'open-eqa' / 'open-eqa-v0-184-questions.json'}")) == 184
    )
    aeqa = load_benchmark(f"a-eqa:{SHARED / 'a-eqa' / 'aeqa_questions-41.json'}")
    assert len(aeqa) == 41 and all(q.habitat_start is not None for q in aeqa)
