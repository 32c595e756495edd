"""The evaluation runner: run directory, resume, crash safety, errors, shards, trials, executors.

The runner is exercised through ``EvalOptions.components`` with the TEST DOUBLE below (a fake
simulator, perception and agent that are deterministic, cheap and can be made to fail), so these
tests check the runner itself; the end-to-end test with the real agent is in test_cli.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
import zlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from fasteqa import rundir
from fasteqa.errors import ConfigError, DataFormatError
from fasteqa.evaluate import EvalOptions, parse_shard, run_evaluation
from fasteqa.perception.base import Usage
from fasteqa.progress import Progress
from fasteqa.records import AnswerResult, EpisodeResult, MemoryItem, StepRecord
from fasteqa.report import EPISODE_REPORT, RUN_REPORT
from fasteqa.rundir import episode_dir_name
from fasteqa.types import EpisodeTask, Observation, ParsedQuestion, Pose, Question, SceneMetadata, Target

TESTS = Path(__file__).resolve().parent
FAKE = "test_evaluate:fake_components"

# ----------------------------------------------------------------------------- the test double


class FakeSim:
    """TEST DOUBLE: a 6x4 m empty scene with two rooms; observations are tiny constant images."""

    def __init__(self, scene_id: str):
        self.scene_id = scene_id
        self.navigable_area_m2 = 24.0
        self.navigable_bbox_area_m2 = 24.0
        self.metadata = SceneMetadata(scene_id, np.array([[0.0, 6.0], [0.0, 4.0], [0.0, 2.5]]))
        self.closed = False
        self.floor_height_m = None

    def prepare_start(self, init_pose, benchmark_start):
        return init_pose

    def is_navigable(self, x, y):
        return 0.0 <= x <= 6.0 and 0.0 <= y <= 4.0

    def close(self) -> None:
        self.closed = True


@dataclass(frozen=True)
class FakeFrontier:
    center_xy: tuple[float, float]
    score: float
    size: int


@dataclass(frozen=True, eq=False)
class FakeMaps:
    occupied: np.ndarray
    explored: np.ndarray
    origin: tuple[float, float]
    voxel_size_m: float


class FakeReasoner:
    def __init__(self):
        self.usage = Usage()


class FakePerception:
    """TEST DOUBLE: counts model calls like a real backend would."""

    def __init__(self):
        self.reasoner = FakeReasoner()

    def usage(self):
        return self.reasoner.usage.snapshot()

    def set_trial(self, trial):
        self.trial = trial

    def bind_scene(self, metadata):  # the worker tells perception the scene before each episode
        self.scene_id = metadata.scene_id


def _h(text: str) -> int:
    return zlib.crc32(text.encode())


class FakeAgent:
    """TEST DOUBLE: a deterministic episode. The number of steps and whether the answer is right
    follow from the question id and the seed; ids containing "boom" raise inside the episode."""

    def __init__(self, config: FakeConfig, perception: FakePerception):
        self.seed, self.perception = config.seed, perception

    def step_budget(self, sim) -> int:
        return 14

    def run(self, sim, question: EpisodeTask, observer=None) -> EpisodeResult:
        assert isinstance(question, EpisodeTask)  # never the benchmark's Question with its answer
        if "boom" in question.question_id:
            raise RuntimeError("simulated failure inside the episode")
        if "crash" in question.question_id:
            os._exit(3)  # the worker process dies (a segfault in a driver, the OOM killer)
        h = _h(f"{question.question_id}:{self.seed}")
        n_steps = 2 + h % 4
        delay = float(os.environ.get("FAKE_STEP_S", "0"))
        x, y = 1.0, 1.0
        records = []
        for i in range(n_steps):
            time.sleep(delay)
            pose = Pose(x + 0.5 * i, y + 0.3 * i, 0.4 * i)
            rec = StepRecord(
                step=i,
                pose=pose,
                action="move",
                step_type="global" if i else "spin",
                rooms_seen=("kitchen",),
                target_scores=(0.1 * i,),
                vqa_score=0.2,
                memory=((0, 0, 0.3),),
                timings_s={"render": 0.001, "perception": 0.002},
                model_calls={"reasoner": 1},
                goal=(5.0, 3.0),
                note="<b>step note</b>",
                counted=bool(i),  # the first record is a free spin view (the old accounting)
            )
            records.append(rec)
            rgb = np.full((24, 32, 3), 40 * i % 255, dtype=np.uint8)
            obs = Observation(
                rgb=rgb,
                depth=np.ones((24, 32), np.float32),
                T_world_camera=np.eye(4),
                K=np.array([[16.0, 0, 16], [0, 16.0, 12], [0, 0, 1]]),
                pose=pose,
            )
            occ = np.zeros((60, 40), bool)
            occ[0, :] = occ[-1, :] = True
            exp = np.zeros((60, 40), bool)
            exp[: 10 * (i + 1), :] = True
            self.perception.reasoner.usage.add("reasoner", prompt_tokens=10, completion_tokens=2)
            if observer is not None:
                observer.on_step(
                    rec,
                    obs,
                    FakeMaps(occ, exp, (0.0, 0.0), 0.1),
                    [FakeFrontier((2.0, 2.0), 0.8, 12)],
                    [FakeFrontier((5.5, 3.5), 0.4, 4)],
                )
        # The double answers by the rule make_questions sets answers with, except when h % 3 == 0.
        letter = "ABCD"[int(question.question_id[1:4]) % 4] if h % 3 else "D"
        if question.choices is None:
            letter = "a sofa"
        mem_obs = Observation(
            rgb=np.zeros((6, 8, 3), np.uint8),
            depth=np.ones((6, 8), np.float32),
            T_world_camera=np.eye(4),
            K=np.eye(3),
            pose=Pose(1, 1),
        )
        result = EpisodeResult(
            task=question,
            parsed=ParsedQuestion((Target("sofa"),), ("living room",), "identification"),
            answer=AnswerResult(letter, reasoning="I saw <script>alert(1)</script> a sofa"),
            steps=tuple(records),
            memory=(MemoryItem(0, 0, mem_obs, 0.3, 0.2, 0.5),),
            max_steps=14,
            stopped=True,
            stop_reason="decider",
            path_length_m=1.5 * n_steps,
            navigable_area_m2=sim.navigable_area_m2,
        )
        if observer is not None:
            observer.on_end(result)
        return result


class FakeJudge:
    def score(self, question, answer, prediction, extra_answers=()):
        return 5 if prediction == answer else 2


def fake_components():
    from fasteqa.runner.jobs import Components

    def perception(config):
        p = FakePerception()
        p.judge = FakeJudge()
        return p

    return Components(lambda scene_id, config: FakeSim(scene_id), perception, FakeAgent)


def make_questions(n: int, with_boom: bool = False, open_every: int = 0) -> list[Question]:
    qs = []
    for i in range(n):
        qid = f"q{i:03d}" + ("-boom" if with_boom and i == 1 else "")
        if open_every and i % open_every == open_every - 1:
            qs.append(
                Question(
                    qid,
                    f"procedural:{i % 2}",
                    f"What is in room {i}?",
                    None,
                    "a sofa",
                    category="identification",
                    gt_path_length_m=3.0,
                )
            )
        else:
            qs.append(
                Question(
                    qid,
                    f"procedural:{i % 2}",
                    f"Where is thing {i}?",
                    ("a", "b", "c", "d"),
                    "ABCD"[i % 4],
                    category=("location", "count", "existence")[i % 3],
                    gt_path_length_m=2.0,
                )
            )
    return qs


def write_benchmark(path: Path, questions: list[Question]) -> str:
    with open(path, "w") as f:
        for q in questions:
            f.write(
                json.dumps(
                    {
                        "question_id": q.question_id,
                        "scene_id": q.scene_id,
                        "question": q.question,
                        "choices": list(q.choices) if q.choices else None,
                        "answer": q.answer,
                        "category": q.category,
                        "gt_path_length_m": q.gt_path_length_m,
                    }
                )
                + "\n"
            )
    return str(path)


@dataclass(frozen=True)
class FakePerceptionConfig:
    judge: str = "fake-judge"
    oracle_roles: tuple[str, ...] = ()
    prompt_set: str = "default"  # config.json records its prompt hashes


@dataclass(frozen=True)
class FakeConfig:
    """TEST DOUBLE of FastEQAConfig: what the runner uses of it (seed, perception.judge,
    oracle_roles, to_dict, pickling)."""

    policy: str = "blind"
    seed: int = 0
    trial_start_jitter_m: float = 0.25
    trial_start_jitter_deg: float = 30.0
    perception: FakePerceptionConfig = FakePerceptionConfig()

    @property
    def oracle_roles(self) -> tuple[str, ...]:
        return self.perception.oracle_roles

    def to_dict(self) -> dict:
        return {"policy": self.policy, "seed": self.seed}

    def with_overrides(self, overrides: dict) -> FakeConfig:
        return dataclasses.replace(self, **overrides)


CHEAP = FakeConfig()
VOLATILE = {"episode_time_s", "step_time_s", "loop_time_s", "parse_time_s", "answer_time_s"}


def stable(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in VOLATILE}


def stable_summary(summary: dict) -> dict:
    timing = ("mean_step_time_s", "step_time_s", "step_time_breakdown_s")
    return {k: v for k, v in summary.items() if k not in timing}


# ----------------------------------------------------------------------------- tests


def test_run_directory_rows_and_summary(tmp_path):
    qs = make_questions(5, with_boom=True, open_every=5)
    opts = EvalOptions(components=FAKE, episode_report=EPISODE_REPORT, run_report=RUN_REPORT)
    out = run_evaluation("bench.jsonl", tmp_path / "run", CHEAP, opts, questions=qs)
    run = tmp_path / "run"
    for name in ("config.json", "results.jsonl", "summary.json", "report.html"):
        assert (run / name).exists(), name
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["config"] == CHEAP.to_dict() and cfg["benchmark"] == "bench.jsonl"
    assert cfg["fasteqa_version"] and "git_sha" in cfg and "prompt_hashes" in cfg
    rows = rundir.read_results(run / "results.jsonl")
    assert len(rows) == 5 and out.n_run == 5
    required = [
        "question_id",
        "trial",
        "scene_id",
        "question",
        "category",
        "choices",
        "answer",
        "prediction",
        "correct",
        "llm_score",
        "steps",
        "max_steps",
        "first_evidence_step",
        "path_length_m",
        "gt_path_length_m",
        "stopped",
        "stop_reason",
        "targets",
        "rooms",
        "memory_size",
        "step_time_s",
        "model_calls",
        "tokens",
        "error",
    ]
    for r in rows:
        assert set(required) <= set(r), set(required) - set(r)
    by_id = {r["question_id"]: r for r in rows}
    boom = by_id["q001-boom"]
    assert boom["error"].startswith("RuntimeError: simulated failure") and boom["correct"] is False
    assert (run / "episodes" / episode_dir_name("q001-boom", 0) / "error.txt").exists()
    ok = by_id["q000"]
    frames = 2 + _h("q000:0") % 4
    assert ok["error"] is None and ok["frames"] == frames and ok["steps"] == frames - 1  # spin not counted
    assert ok["correct"] == (ok["prediction"] == ok["answer"])
    assert ok["model_calls"] == {"reasoner": frames}
    assert ok["tokens"]["total"] == 12 * frames
    assert set(ok["step_time_s"]) == {"total", "render", "mapping", "planning", "perception", "reasoning"}
    assert ok["step_time_s"]["render"] == pytest.approx(0.001 * frames)
    assert ok["oracle_roles"] == []  # the fake perception config names no oracle role
    open_row = by_id["q004"]
    assert open_row["correct"] is None and open_row["llm_score"] == 5  # judged by the judge role
    summary = json.loads((run / "summary.json").read_text())
    assert summary["n_episodes"] == 5 and summary["n_errors"] == 1 and summary["oracle_roles"] == []
    mc = [r for r in rows if r["choices"]]
    assert summary["success_rate"] == pytest.approx(100 * sum(bool(r["correct"]) for r in mc) / len(mc))
    # Every episode folder has its report, step log, maps, views and animation.
    ep = run / "episodes" / episode_dir_name("q000", 0)
    for name in (
        "episode.html",
        "episode.json",
        "maps.npz",
        "animation.gif",
        "views/step_0000.jpg",
        "topdown/step_0000.png",
        "memory/t0_s0000.jpg",
    ):
        assert (ep / name).exists(), name


def test_reports_are_drawn_only_by_the_drawers_the_caller_names(tmp_path):
    qs = make_questions(2)
    plain = run_evaluation("b", tmp_path / "plain", CHEAP, EvalOptions(components=FAKE), questions=qs)
    ep = tmp_path / "plain" / "episodes" / episode_dir_name("q000", 0)
    assert (ep / "episode.json").exists() and (ep / "maps.npz").exists() and (ep / "views").is_dir()
    assert not (ep / "episode.html").exists() and not (ep / "topdown").exists()
    assert not (tmp_path / "plain" / "report.html").exists() and plain.summary["n_episodes"] == 2
    assert (tmp_path / "plain" / "summary.json").exists()

    drawn = EvalOptions(components=FAKE, episode_report=EPISODE_REPORT, run_report=RUN_REPORT)
    run_evaluation("b", tmp_path / "drawn", CHEAP, drawn, questions=qs)
    assert (tmp_path / "drawn" / "report.html").exists()
    assert (tmp_path / "drawn" / "episodes" / episode_dir_name("q000", 0) / "episode.html").exists()
    # report=False keeps report.html out even with a drawer named (benchmarks/agent_acceptance.py).
    quiet = dataclasses.replace(drawn, report=False, record=False)
    run_evaluation("b", tmp_path / "data", CHEAP, quiet, questions=qs)
    assert not (tmp_path / "data" / "report.html").exists() and not (tmp_path / "data" / "episodes").exists()
    with pytest.raises(ConfigError, match="run_report must be 'module:function'"):
        EvalOptions(run_report="fasteqa.report.run")


def test_rerun_skips_finished_and_refuses_other_config(tmp_path):
    qs = make_questions(4)
    run = tmp_path / "run"
    run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, limit=2), questions=qs)
    again = run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE), questions=qs)
    assert (again.n_run, again.n_skipped) == (2, 2)
    rows = rundir.read_results(run / "results.jsonl")
    assert Counter(r["question_id"] for r in rows) == Counter({q.question_id: 1 for q in qs})
    other = CHEAP.with_overrides({"seed": 7})
    with pytest.raises(ConfigError, match="different configuration.*seed.*--force"):
        run_evaluation("b", run, other, EvalOptions(components=FAKE), questions=qs)
    forced = run_evaluation("b", run, other, EvalOptions(components=FAKE, force=True), questions=qs)
    assert forced.n_run == 4 and list(run.glob("results.*.jsonl"))  # old results kept aside
    with pytest.raises(ConfigError, match="nothing to resume"):
        run_evaluation(
            "b", tmp_path / "empty", CHEAP, EvalOptions(components=FAKE, resume=True), questions=qs
        )


def test_torn_last_line_is_repaired_and_rerun(tmp_path):
    qs = make_questions(3)
    run = tmp_path / "run"
    run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, record=False), questions=qs)
    res = run / "results.jsonl"
    lines = res.read_text().splitlines(keepends=True)
    res.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])  # killed mid-write
    assert len(rundir.read_results(res)) == 2
    again = run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, record=False), questions=qs)
    assert again.n_run == 1
    rows = rundir.read_results(res)
    assert sorted(r["question_id"] for r in rows) == ["q000", "q001", "q002"]
    res.write_text(res.read_text().replace("\n", "\n{broken\n", 1))
    with pytest.raises(DataFormatError, match=r"results.jsonl:2"):
        rundir.read_results(res)


def test_unreadable_config_json_is_a_data_format_error(tmp_path):
    from fasteqa.evaluate import plan_evaluation

    qs = make_questions(2)
    run = tmp_path / "run"
    run.mkdir()
    for text in ("{not json", "[1, 2]"):
        (run / "config.json").write_text(text)
        with pytest.raises(DataFormatError, match="config.json"):
            plan_evaluation("b", run, CHEAP, EvalOptions(components=FAKE), questions=qs)
        with pytest.raises(DataFormatError, match="config.json"):
            run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, record=False), questions=qs)


def test_trials_shards_and_limit(tmp_path):
    qs = make_questions(6)
    rows = []
    for i in range(3):
        out = run_evaluation(
            "b",
            tmp_path / f"s{i}",
            CHEAP,
            EvalOptions(components=FAKE, trials=2, shard=(i, 3), limit=5, record=False),
            questions=qs,
        )
        rows += out.rows
    keys = sorted((r["question_id"], r["trial"]) for r in rows)
    assert keys == sorted((f"q{i:03d}", t) for i in range(5) for t in range(2))
    seeds = {(r["question_id"], r["trial"]): r["seed"] for r in rows}
    assert seeds[("q000", 0)] == 0 and seeds[("q000", 1)] == 1
    assert parse_shard("1/4") == (1, 4)
    with pytest.raises(ConfigError, match="shard"):
        parse_shard("4/4")
    with pytest.raises(ConfigError, match="trials"):
        EvalOptions(trials=0)


@pytest.mark.slow
def test_process_pool_matches_serial_and_reports_steps(tmp_path):
    qs = make_questions(4, with_boom=True)
    serial = run_evaluation(
        "b", tmp_path / "serial", CHEAP, EvalOptions(components=FAKE, record=False), questions=qs
    )
    stream = _Stream()
    prog = Progress(0, stream=stream, interactive=True, min_interval_s=0.0)
    pooled = run_evaluation(
        "b", tmp_path / "pool", CHEAP, EvalOptions(components=FAKE, workers=2), questions=qs, progress=prog
    )
    assert [stable(r) | {"episode_dir": None} for r in pooled.rows] == [
        stable(r) | {"episode_dir": None} for r in serial.rows
    ]
    assert stable_summary(pooled.summary) == stable_summary(serial.summary)
    text = stream.getvalue()
    assert "4/4 episodes" in text and "step " in text and "success" in text


@pytest.mark.slow
def test_a_dying_worker_fails_only_its_own_episode(tmp_path):
    qs = make_questions(5)
    qs[2] = Question("q002-crash", "procedural:0", "Where?", ("a", "b"), "A", category="location")
    out = run_evaluation(
        "b", tmp_path / "run", CHEAP, EvalOptions(components=FAKE, workers=2, record=False), questions=qs
    )
    errors = {r["question_id"]: r["error"] for r in out.rows}
    assert errors.pop("q002-crash") == "RuntimeError: the worker process died while running this episode"
    assert set(errors) == {"q000", "q001", "q003", "q004"} and not any(errors.values())


class _Stream:
    def __init__(self):
        self.parts: list[str] = []

    def write(self, s: str) -> None:
        self.parts.append(s)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False

    def getvalue(self) -> str:
        return "".join(self.parts)


_KILL_SCRIPT = """
import sys
from fasteqa.evaluate import EvalOptions, run_evaluation
from fasteqa.report import EPISODE_REPORT
from test_evaluate import make_questions, FAKE, CHEAP
qs = make_questions(int(sys.argv[2]), open_every=4)
run_evaluation("bench", sys.argv[1], CHEAP,
               EvalOptions(components=FAKE, trials=2, record=sys.argv[3] == "1",
                           episode_report=EPISODE_REPORT), questions=qs)
"""


def _eval_subprocess(out: Path, n: int, record: bool, step_s: float) -> subprocess.Popen:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(TESTS), *sys.path]),
        "FAKE_STEP_S": str(step_s),
        "OPENBLAS_NUM_THREADS": "1",
    }
    return subprocess.Popen(
        [sys.executable, "-c", _KILL_SCRIPT, str(out), str(n), "1" if record else "0"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


@pytest.mark.slow
def test_kill9_and_rerun_loses_and_duplicates_nothing(tmp_path):
    """Acceptance: kill -9 a running eval at a random moment, rerun the same command."""
    n = 8  # x 2 trials = 16 episodes of ~0.1-0.25 s
    ref = _eval_subprocess(tmp_path / "ref", n, True, 0.04)
    assert ref.wait(timeout=120) == 0, ref.stderr.read().decode()
    ref_rows = rundir.read_results(tmp_path / "ref" / "results.jsonl")
    rng = random.Random(os.getpid())
    run = tmp_path / "killed"
    kills = 0
    for _ in range(2):
        p = _eval_subprocess(run, n, True, 0.04)
        time.sleep(rng.uniform(0.8, 2.0))
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            kills += 1
        p.wait(timeout=60)
    final = _eval_subprocess(run, n, True, 0.04)
    assert final.wait(timeout=120) == 0, final.stderr.read().decode()
    assert kills >= 1
    rows = rundir.read_results(run / "results.jsonl")
    keys = [rundir.row_key(r) for r in rows]
    assert len(keys) == len(set(keys)) == 2 * n  # none lost, none duplicated
    key = rundir.row_key
    assert sorted((stable(r) | {"episode_dir": None} for r in rows), key=key) == sorted(
        (stable(r) | {"episode_dir": None} for r in ref_rows), key=key
    )
    s_ref = json.loads((tmp_path / "ref" / "summary.json").read_text())
    s_run = json.loads((run / "summary.json").read_text())
    assert stable_summary(s_run) == stable_summary(s_ref)
    for r in rows:
        assert (run / r["episode_dir"] / "episode.html").exists()


def test_ray_executor_matches_local(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    qs = make_questions(3)
    local = run_evaluation(
        "b", tmp_path / "local", CHEAP, EvalOptions(components=FAKE, record=False), questions=qs
    )
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), *sys.path]))
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_evaluation(
            "b",
            tmp_path / "ray",
            CHEAP,
            EvalOptions(components=FAKE, executor="ray", record=False),
            questions=qs,
        )
    finally:
        ray.shutdown()
    assert [stable(r) for r in remote.rows] == [stable(r) for r in local.rows]
    assert math.isclose(remote.summary["success_rate"], local.summary["success_rate"])
