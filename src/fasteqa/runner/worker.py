"""One episode, worker side: build (or reuse) the simulator, perception and agent, run the
question, and turn the ``EpisodeResult`` into a results.jsonl row (``fasteqa.runner.rows``). The
row of an open question leaves the worker unscored: the runner's own process judges it
(``fasteqa.runner.judging``), so no worker writes the judge cache.

A worker process keeps its last simulator (a house and its GL context, or an HM3D scene, are costly
to build) and its perception bundle (models are costly to load) between episodes. In habitat the
agent is placed at each question's start (``Simulator.prepare_start``), so questions
of one scene on different storeys share the simulator. Any exception inside an
episode becomes the row's ``error``; the traceback is saved in the episode folder.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
import traceback
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from fasteqa.errors import SceneError
from fasteqa.runner.jobs import Components, EpisodeJob, load_components
from fasteqa.runner.rows import build_row, error_row
from fasteqa.runner.simulators import missing_start
from fasteqa.runner.trials import trial_start
from fasteqa.scrub import register_config, scrub

log = logging.getLogger(__name__)

# ----------------------------------------------------------------------------- worker state

_CACHE: dict[str, Any] = {}


def _resolve(spec: str) -> Components:
    if spec not in _CACHE:
        _CACHE[spec] = load_components(spec)
    return _CACHE[spec]


def _simulator(comp: Components, scene_id: str, config: Any, options: dict[str, Any] | None = None) -> Any:
    options = options or {}
    key = json.dumps(
        [
            scene_id,
            _as_dict(getattr(config, "camera", None)),
            _as_dict(getattr(config, "house", None)),
            options,
        ],
        sort_keys=True,
        default=str,
    )
    cached = _CACHE.get("sim")
    if cached is not None and cached[0] == key:
        return cached[1]
    if cached is not None:
        _CACHE.pop("sim")
        try:
            cached[1].close()
        except Exception as e:  # noqa: BLE001 - a failed clean-up must not fail the next episode
            warnings.warn(
                f"closing the simulator of {cached[0][:60]} failed: {e!r}", RuntimeWarning, stacklevel=2
            )
    sim = comp.make_simulator(scene_id, config, **options)
    _CACHE["sim"] = (key, sim)
    return sim


def release_cached() -> None:
    """Close the simulator this process keeps between episodes (the in-process executor calls it
    at the end of a run; pool workers release theirs when they exit)."""
    cached = _CACHE.pop("sim", None)
    if cached is not None:
        try:
            cached[1].close()
        except Exception as e:  # noqa: BLE001 - clean-up only
            warnings.warn(f"closing the simulator failed: {e!r}", RuntimeWarning, stacklevel=2)


def _perception(comp: Components, config: Any) -> Any:
    key = json.dumps(_as_dict(getattr(config, "perception", None)), sort_keys=True, default=str)
    cached = _CACHE.get("perception")
    if cached is None or cached[0] != key:
        _CACHE["perception"] = cached = (key, comp.build_perception(config))
    return cached[1]


def _as_dict(obj: Any) -> Any:
    return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else obj


# ----------------------------------------------------------------------------- one episode


def run_episode(task: EpisodeJob, step_sink: Callable[[str, int, int], None] | None = None) -> dict:
    """Run one episode and return its row; never raises for a failure inside the episode."""
    t0 = time.perf_counter()
    recorder = None
    register_config(task.config)
    try:
        comp = _resolve(task.components)
        config = dataclasses.replace(task.config, seed=task.seed)
        choice, question = task.simulator, task.question
        reason = missing_start(question)
        if reason is not None:
            raise SceneError(reason)
        sim = _simulator(comp, choice.scene_spec(question.scene_id), config, choice.simulator_kwargs())
        # habitat: the benchmark's start, which also selects the storey; else the question's pose
        start = sim.prepare_start(question.init_pose, question.habitat_start)
        # trials after the first: a jittered start and their own sampling seed and cache keys
        start = trial_start(
            sim,
            start,
            question.question_id,
            task.trial,
            task.seed,
            config.trial_start_jitter_m,
            config.trial_start_jitter_deg,
        )
        perception = _perception(comp, config)
        perception.set_trial(task.trial)
        agent = comp.build_agent(config, perception)
        observers: list[Any] = []
        if task.episode_dir is not None:
            from fasteqa.rundir.recorder import EpisodeRecorder

            recorder = EpisodeRecorder(Path(task.episode_dir), sim.metadata, question)
            observers.append(recorder)
        if step_sink is not None:
            budget = agent.step_budget(sim)
            observers.append(_StepReporter(task.label, budget, step_sink))
        usage_before = _usage(perception)
        prov_before = _provenance(perception)
        # Scene-aware backends (the semantic oracle) are told the scene; the agent gets the
        # question as asked and its start, never the ground truth.
        perception.bind_scene(sim.metadata)
        result = agent.run(sim, question.task(start), _Tee(observers) if observers else None)
        usage = _usage_delta(_usage(perception), usage_before)
        provenance = _usage_delta(_provenance(perception), prov_before)
        row = build_row(task, result, usage, time.perf_counter() - t0, provenance=provenance)
        floor = sim.floor_height_m  # habitat: the storey the episode ran on
        row["floor_height_m"] = None if floor is None else round(float(floor), 4)
    except Exception as e:  # noqa: BLE001 - an episode's failure is recorded in its row
        row = error_row(task, e, time.perf_counter() - t0)
        if task.episode_dir is not None:
            _save_traceback(Path(task.episode_dir), e)
        return row
    if recorder is not None:
        try:
            recorder.finish(row, draw=task.episode_report)  # drawing happens here, after the episode
        except Exception as e:  # noqa: BLE001 - a broken report must not lose the result
            row["report_error"] = scrub(f"{type(e).__name__}: {e}")
    log.debug(
        "episode %s (process %d): %s steps, %s, %.2f s",
        task.label,
        os.getpid(),
        row.get("steps"),
        row.get("stop_reason"),
        row.get("episode_time_s") or 0.0,
    )
    return row


class _Tee:
    def __init__(self, observers: list[Any]):
        self.observers = observers

    def on_step(self, record, obs, maps, doorways, frontiers) -> None:
        for o in self.observers:
            o.on_step(record, obs, maps, doorways, frontiers)

    def on_end(self, result) -> None:
        for o in self.observers:
            o.on_end(result)


class _StepReporter:
    """Reports exploration steps (the ones the budget counts) of a running episode."""

    def __init__(self, label: str, budget: int, sink: Callable[[str, int, int], None]):
        self.label, self.budget, self.sink = label, budget, sink
        self.steps = 0

    def on_step(self, record, obs, maps, doorways, frontiers) -> None:
        if record.counts_toward_budget:
            self.steps += 1
        self.sink(self.label, self.steps, self.budget)

    def on_end(self, result) -> None:
        pass


def _save_traceback(episode_dir: Path, exc: BaseException) -> None:
    try:
        episode_dir.mkdir(parents=True, exist_ok=True)
        text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        (episode_dir / "error.txt").write_text(scrub(text), encoding="utf-8")
    except OSError:
        pass  # the row still carries the error


def _usage(perception: Any) -> dict[str, dict[str, int]]:
    try:
        return perception.usage()
    except AttributeError:
        return {}


def _provenance(perception: Any) -> dict[str, dict[str, int]]:
    try:
        return perception.provenance()
    except AttributeError:
        return {}


def _usage_delta(after: Mapping[str, Mapping[str, int]], before: Mapping[str, Mapping[str, int]]) -> dict:
    out = {}
    for role, counts in after.items():
        prev = before.get(role, {})
        d = {k: int(v) - int(prev.get(k, 0)) for k, v in counts.items()}
        if any(d.values()):
            out[role] = d
    return out
