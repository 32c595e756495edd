"""Judging open answers in the runner's own process (never in a worker).

Workers return rows with the prediction and no score; the runner scores each open row as it
arrives, before appending it to results.jsonl, with one ``fasteqa.bench.judge.Scorer``: the only
writer of the run's judge cache (``rundir.JUDGE_CACHE``). ``fasteqa judge`` (``fasteqa.tables.rejudge``)
uses the same pieces to score a finished run again with another judge or prompt.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fasteqa import rundir
from fasteqa.bench.judge import Scorer, setup_judge
from fasteqa.runner.jobs import load_components
from fasteqa.types import Question


def judge_identity(perception: Any) -> str:
    """What besides the backend's name decides a judge's ratings: its settings (the model, the
    server, the decoding) and the room vocabulary, as JSON. "" for a config that has neither."""
    backend = str(getattr(perception, "judge", ""))
    settings_of = getattr(perception, "settings", None)
    settings = settings_of(backend) if callable(settings_of) else None
    data = dataclasses.asdict(settings) if dataclasses.is_dataclass(settings) else settings
    vocabulary = list(getattr(perception, "room_vocabulary", ()) or ())
    if data is None and not vocabulary:
        return ""
    return json.dumps([data, vocabulary], sort_keys=True, default=str)


def judge_scorer(
    config: Any, judge: Any, cache_dir: str | Path | None, prompt: str | Path | None = None
) -> Scorer | None:
    """The scorer of ``judge`` (built from ``config.perception.judge``) with its cache in
    ``cache_dir``; None when the config has no judge."""
    if judge is None:
        return None
    backend = str(config.perception.judge)
    setup = setup_judge(judge, backend, prompt, identity=judge_identity(config.perception))
    return Scorer(setup, None if cache_dir is None else Path(cache_dir) / rundir.JUDGE_CACHE)


def run_scorer(out: Path, config: Any, components: str, questions: Sequence[Question]) -> Scorer | None:
    """The scorer of an evaluation (the config's judge, its own prompt), or None when no selected
    question is open (multiple-choice questions need no judge) or the config has no judge."""
    if not any(not q.is_multiple_choice and q.answer is not None for q in questions):
        return None
    comp = load_components(components)
    build = comp.build_judge or (lambda c: comp.build_perception(c).judge)
    judge = build(config)
    return judge_scorer(config, judge, out)
