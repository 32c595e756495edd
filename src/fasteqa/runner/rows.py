"""The results.jsonl row of an episode (docs/formats.md): from the agent's ``EpisodeResult`` and
the benchmark's ground truth, which only the runner sees; the row of a failed episode."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from fasteqa.errors import ModelResponseError
from fasteqa.records import STAGES, EpisodeResult, StepRecord
from fasteqa.rundir.layout import EPISODES_DIR, episode_dir_name
from fasteqa.runner.jobs import EpisodeJob
from fasteqa.scrub import scrub
from fasteqa.types import Question


def first_evidence_step(records: Sequence[StepRecord], evidence: Sequence[int]) -> int | None:
    """Exploration steps taken before the first view with an evidence object in it (None when no
    view showed one, or the benchmark names no evidence). Computed by the runner from each step's
    visible objects: the agent never sees the evidence."""
    wanted, steps = set(evidence), 0
    if not wanted:
        return None
    for record in records:
        if wanted & set(record.visible_objects):
            return steps
        steps += record.counts_toward_budget
    return None


def is_correct(question: Question, prediction: str | None) -> bool | None:
    """Multiple choice: the predicted letter equals the answer letter; open questions: None."""
    if not question.is_multiple_choice or question.answer is None:
        return None
    if not prediction:
        return False
    return prediction.strip().upper()[:1] == question.answer.strip().upper()[:1]


def _base_row(task: EpisodeJob) -> dict[str, Any]:
    q = task.question
    return {
        "question_id": q.question_id,
        "trial": task.trial,
        "seed": task.seed,
        "benchmark": q.benchmark,
        "scene_id": q.scene_id,
        "simulator": task.simulator.kind,
        "question": q.question,
        "category": q.category,
        "label": q.label,
        "choices": list(q.choices) if q.choices else None,
        "answer": q.answer,
        "gt_path_length_m": q.gt_path_length_m,
        "evidence": list(q.evidence),
        "episode_dir": None
        if task.episode_dir is None
        else f"{EPISODES_DIR}/{episode_dir_name(q.question_id, task.trial)}",
        "oracle_roles": list(task.config.oracle_roles),
    }


def provenance_fields(provenance: Mapping[str, Mapping[str, int]] | None) -> dict[str, Any]:
    """``served_models`` {role: [model ids]} and ``fallbacks`` {role: {kind: n}} of a row, from the
    episode's ``Perception.provenance()`` difference (``served:<id>`` / ``fallback:<kind>`` counts)."""
    served: dict[str, list[str]] = {}
    fallbacks: dict[str, dict[str, int]] = {}
    for role, counts in sorted((provenance or {}).items()):
        for key, n in sorted(counts.items()):
            if not n:
                continue
            what, _, name = key.partition(":")
            if what == "served":
                served.setdefault(role, []).append(name)
            elif what == "fallback":
                fallbacks.setdefault(role, {})[name] = int(n)
    return {"served_models": served, "fallbacks": fallbacks}


def build_row(
    task: EpisodeJob,
    result: EpisodeResult,
    usage: Mapping[str, Mapping[str, int]],
    wall_time_s: float,
    provenance: Mapping[str, Mapping[str, int]] | None = None,
) -> dict[str, Any]:
    """The results.jsonl row of a finished episode (keys of docs/formats.md §2 plus a few more)."""
    q = task.question
    prediction = result.answer.answer
    # ``steps`` counts the steps the budget limits (the agent's own count): the initial spin's views
    # when they count (agent.spin_counts_as_steps), never the final stop / done record. ``frames``
    # counts every record: the loop iterations, spin views and final record included.
    n_steps = sum(1 for s in result.steps if s.counts_toward_budget)
    stage_totals = Counter()
    step_calls = Counter()
    step_images = Counter()
    for s in result.steps:
        stage_totals.update({k: float(v) for k, v in s.timings_s.items()})
        step_calls.update(s.model_calls)
        step_images.update(s.model_images)
    loop_time = sum(stage_totals.values())  # the loop iterations only: no parse, no final answer
    stage_totals["reasoning"] += result.parse_time_s + result.answer_time_s
    # Seconds of the whole episode per stage, parse and answer included (summary.json divides by
    # the steps).
    step_time = {"total": sum(stage_totals.values()), **{k: stage_totals.get(k, 0.0) for k in STAGES}}
    model_calls = {r: int(c.get("calls", 0)) for r, c in usage.items() if c.get("calls")} or dict(step_calls)
    prompt_t = sum(int(c.get("prompt_tokens", 0)) for c in usage.values())
    completion_t = sum(int(c.get("completion_tokens", 0)) for c in usage.values())
    row = _base_row(task)
    row.update(
        {
            "prediction": prediction,
            "correct": is_correct(q, prediction),
            "llm_score": None,
            "judge": None,  # scored in the runner's process (fasteqa.runner.judging)
            "steps": n_steps,
            "max_steps": result.max_steps,
            "frames": len(result.steps),
            # what a step means differs per method: the views fused into the map and the metres
            # walked compare across methods where ``steps`` does not (docs/formats.md)
            "views": result.views,
            "glimpses": result.glimpses,
            "first_evidence_step": first_evidence_step(result.steps, q.evidence),
            "path_length_m": round(float(result.path_length_m), 4),
            "start_pose": _pose_dict(result.steps[0].pose) if result.steps else None,
            "navigable_area_m2": result.navigable_area_m2,
            "budget_area_m2": result.budget_area_m2,
            "stopped": result.stopped,
            "stop_reason": result.stop_reason,
            "targets": [t.text for t in result.parsed.targets],
            "rooms": list(result.parsed.rooms),
            "question_type": result.parsed.question_type,
            "memory_size": len(result.memory),
            "step_time_s": {k: round(v, 6) for k, v in step_time.items()},
            "loop_time_s": round(loop_time, 6),
            "parse_time_s": round(result.parse_time_s, 6),
            "answer_time_s": round(result.answer_time_s, 6),
            "episode_time_s": round(wall_time_s, 4),
            "model_calls": model_calls,
            "model_images": dict(step_images),
            "tokens": {"prompt": prompt_t, "completion": completion_t, "total": prompt_t + completion_t},
            **provenance_fields(provenance),
            "answer_source": result.answer_source,
            "reasoning": (result.answer.reasoning or "")[:4000],
            "extra_answers": list(q.extra_answers),
            "error": None,
        }
    )
    return row


def _pose_dict(pose: Any) -> dict[str, float]:
    """Where the agent started, our world frame: {x, y} metres, yaw radians."""
    return {"x": round(float(pose.x), 4), "y": round(float(pose.y), 4), "yaw": round(float(pose.yaw_rad), 5)}


def error_row(task: EpisodeJob, exc: BaseException, wall_time_s: float = 0.0) -> dict[str, Any]:
    """The row of an episode that failed: wrong for multiple choice, σ = 1 for open questions."""
    q = task.question
    row = _base_row(task)
    row.update(
        {
            "prediction": None,
            "correct": False if q.is_multiple_choice else None,
            "llm_score": 1 if not q.is_multiple_choice and q.answer is not None else None,
            "judge": None,
            "steps": 0,
            "max_steps": None,
            "views": None,
            "glimpses": None,
            "first_evidence_step": None,
            "path_length_m": None,
            "start_pose": None,
            "floor_height_m": None,
            "navigable_area_m2": None,
            "budget_area_m2": None,
            "stopped": False,
            "stop_reason": "error",
            "targets": list(q.targets),
            "rooms": list(q.rooms),
            "question_type": None,
            "memory_size": 0,
            "step_time_s": None,
            "loop_time_s": None,
            "parse_time_s": None,
            "answer_time_s": None,
            "episode_time_s": round(wall_time_s, 4),
            "model_calls": {},
            "model_images": {},
            "tokens": {"prompt": 0, "completion": 0, "total": 0},
            "served_models": {},
            "fallbacks": {},
            "answer_source": None,
            "reasoning": "",
            "extra_answers": list(q.extra_answers),
            "error": scrub(f"{type(exc).__name__}: {exc}")[:2000],
            "model_error": model_error_of(exc),
        }
    )
    return row


def model_error_of(exc: BaseException) -> dict[str, Any] | None:
    """{role, model, server, kind} of the model error behind ``exc`` (itself or a cause), None when
    the episode did not fail on a model call."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, ModelResponseError):
            return {"role": e.role, "model": e.model, "server": e.server, "kind": e.kind}
        e = e.__cause__ or e.__context__
    return None
