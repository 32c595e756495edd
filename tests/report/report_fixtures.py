"""Helpers of the report tests: a small recorded episode and a run directory built from it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fasteqa import rundir
from fasteqa.bench.metrics import summarize
from fasteqa.records import AnswerResult, EpisodeResult, MemoryItem, StepRecord
from fasteqa.report.episode_page import draw_episode
from fasteqa.rundir import episode_dir_name
from fasteqa.rundir.recorder import EpisodeRecorder
from fasteqa.types import (
    ObjectInfo,
    Observation,
    ParsedQuestion,
    Pose,
    Question,
    RoomInfo,
    SceneMetadata,
    Target,
)

EVIL = "<script>window.__pwned = 1</script><b>bold</b>"


class Marker:
    def __init__(self, xy, score, size):
        self.center_xy, self.score, self.size = xy, score, size


class Maps:
    def __init__(self, occupied, explored):
        self.occupied, self.explored = occupied, explored
        self.origin = (0.0, 0.0)
        self.voxel_size_m = 0.1


def metadata() -> SceneMetadata:
    rooms = (
        RoomInfo(1, "kitchen", "kitchen", ((0, 0), (4, 0), (4, 5), (0, 5))),
        RoomInfo(2, "living room", "living room", ((4, 0), (8, 0), (8, 5), (4, 5))),
    )
    objects = (ObjectInfo(7, "sofa", 2, (6.5, 2.5, 0.4), (2.0, 0.9, 0.8), color="blue"),)
    return SceneMetadata(
        "procedural:1",
        np.array([[0.0, 8.0], [0.0, 5.0], [0.0, 2.5]]),
        rooms,
        objects,
        categories=("background", "sofa"),
    )


def record_episode(folder: Path, question: Question, n_steps: int = 4, answer: str = "A") -> dict:
    """Drive an EpisodeRecorder like the agent would; return the row it was finished with."""
    rec = EpisodeRecorder(folder, metadata(), question)
    occ = np.zeros((80, 50), bool)
    occ[:, 0] = occ[:, -1] = occ[0, :] = occ[-1, :] = True
    K = np.array([[80.0, 0, 80], [0, 80.0, 60], [0, 0, 1]])
    for i in range(n_steps):
        pose = Pose(1.0 + i, 2.0, 0.3 * i)
        exp = np.zeros_like(occ)
        exp[: 15 * (i + 1), 5:45] = True
        rgb = np.zeros((120, 160, 3), np.uint8)
        rgb[..., 0] = 30 * i
        rgb[40:80, 60:100] = (200, 180, 40)
        obs = Observation(rgb, np.ones((120, 160), np.float32), np.eye(4), K, pose)
        step_type = "spin" if i == 0 else ("local" if i % 2 else "global")
        r = StepRecord(
            i,
            pose,
            "move" if i < n_steps - 1 else "stop",
            step_type,
            rooms_seen=("kitchen",),
            target_scores=(0.2 * i,),
            vqa_score=0.1 * i,
            memory=((0, max(0, i - 1), 0.3),),
            timings_s={"render": 0.01, "mapping": 0.002},
            goal=(6.0, 2.5),
            note=EVIL if i == n_steps - 1 else "",
        )
        rec.on_step(r, obs, Maps(occ, exp), [Marker((4.0, 2.5), 0.9, 9)], [Marker((7.0, 4.0), 0.5, 3)])
    mem_obs = Observation(
        np.full((30, 40, 3), 90, np.uint8), np.ones((30, 40), np.float32), np.eye(4), K / 4, Pose(2, 2)
    )
    result = EpisodeResult(
        question,
        ParsedQuestion((Target("sofa"),), ("living room",), "location"),
        AnswerResult(answer, reasoning=f"The sofa is blue. {EVIL}"),
        steps=(),
        memory=(MemoryItem(0, 1, mem_obs, 0.6, 0.5, 0.8),),
        max_steps=12,
        stopped=True,
        stop_reason="decider",
        path_length_m=3.0,
    )
    rec.on_end(result)
    row = {
        "question_id": question.question_id,
        "trial": 0,
        "benchmark": "procedural",
        "scene_id": question.scene_id,
        "question": question.question,
        "category": question.category,
        "choices": list(question.choices) if question.choices else None,
        "answer": question.answer,
        "prediction": answer,
        "correct": answer == question.answer if question.choices else None,
        "llm_score": None if question.choices else 3,
        "steps": n_steps - 1,
        "max_steps": 12,
        "first_evidence_step": 2,
        "path_length_m": 3.0,
        "gt_path_length_m": 2.5,
        "navigable_area_m2": 16.0,
        "stopped": True,
        "stop_reason": "decider",
        "targets": ["sofa"],
        "rooms": ["living room"],
        "memory_size": 1,
        "step_time_s": {"total": 0.05, "render": 0.04, "mapping": 0.01},
        "model_calls": {"reasoner": 2, "parser": 1},
        "tokens": {"prompt": 100, "completion": 20, "total": 120},
        "error": None,
        "episode_dir": folder.relative_to(folder.parent.parent.parent).as_posix(),
    }
    rec.finish(row, draw=draw_episode)
    return row


def make_run_dir(tmp_path: Path) -> Path:
    """A run directory with three episodes (one with a hostile model answer) and its report."""
    from fasteqa.report.run import write_run_report

    run = tmp_path / "run"
    q1 = Question(
        "q-1", "procedural:1", "Where is the sofa?", ("kitchen", "living room"), "B", category="location"
    )
    q2 = Question(
        "q-2", "procedural:1", "What colour is the sofa?", ("red", "blue"), "B", category="attribute"
    )
    q3 = Question("q-3", "procedural:1", "What is on the sofa?", None, "a cushion", category="identification")
    rows = [
        record_episode(run / "episodes" / episode_dir_name("q-1", 0), q1, answer="B"),
        record_episode(run / "episodes" / episode_dir_name("q-2", 0), q2, answer="A"),
        record_episode(run / "episodes" / episode_dir_name("q-3", 0), q3, answer=EVIL),
    ]
    rows.append(
        {
            **rows[0],
            "question_id": "q-4",
            "error": "RuntimeError: <img src=x onerror=alert(1)>",
            "episode_dir": None,
            "correct": False,
            "prediction": None,
        }
    )
    with rundir.ResultsWriter(run / "results.jsonl") as w:
        for r in rows:
            w.append(r)
    rundir.write_json_atomic(
        run / "config.json",
        {
            "benchmark": "tiny.jsonl",
            "config": {
                "policy": "fast-eqa",
                "seed": 0,
                "perception": {"parser": "semantic", "reasoner": "openai"},
            },
            "fasteqa_version": "0.1.0",
            "git_sha": None,
            "prompt_hashes": {},
        },
    )
    summary = summarize(rows, "procedural")
    (run / "summary.json").write_text(json.dumps(summary))
    write_run_report(run, rows, summary)
    return run
