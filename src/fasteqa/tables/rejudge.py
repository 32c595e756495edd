"""Scoring the open answers of a run again without exploring again (``fasteqa judge``).

``rejudge_run`` reads a finished (or partial) run directory, rebuilds its configuration from
config.json with another judge backend (and settings) if asked, scores every open row with that
judge and prompt, and rewrites results.jsonl in one atomic replace: each row keeps every field
but ``llm_score`` and ``judge`` (its provenance), byte for byte; multiple-choice rows are not
touched. summary.json (and the report, when a writer is given) is rebuilt from the new rows.

Killed midway, nothing is lost: until the final rename results.jsonl is the old one, and every
judgment already made is in the judge cache, so the rerun asks only for the rest. The run lock
keeps an evaluation of the same directory out while it works. When the judge fails on every answer
it asked about (a server that is down), nothing is rewritten.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fasteqa import rundir
from fasteqa.bench.judge import is_open
from fasteqa.errors import ConfigError, ModelResponseError
from fasteqa.runner.evaluation import RunReportWriter, finalize
from fasteqa.runner.judging import judge_scorer


@dataclass(frozen=True)
class RejudgeOutcome:
    """What ``rejudge_run`` did."""

    out_dir: Path
    rows: list[dict[str, Any]]
    """Every (deduplicated) row of the run after scoring, sorted by (trial, id)."""
    summary: dict[str, Any]
    n_open: int
    """Open rows scored (lines of results.jsonl)."""
    counts: dict[str, int]
    """{judged, cached, unanswered, failed}: how their scores were obtained."""
    judge: dict[str, Any]
    """The judge that scored them: {backend, kind, prompt, prompt_sha256}."""


def judge_config(out: Path, judge: str | None = None, overrides: Mapping[str, Any] | None = None) -> Any:
    """The run's ``FastEQAConfig`` (from config.json) with ``perception.judge = judge`` and the
    ``overrides`` (``{"perception.openai.model": "gpt-4o"}``) applied."""
    from fasteqa.config import FastEQAConfig

    saved = rundir.read_config(out)
    if saved is None or not isinstance(saved.get("config"), dict):
        raise ConfigError(f"{out} has no {rundir.CONFIG_JSON} with the run's configuration")
    changes = dict(overrides or {})
    if judge is not None:
        changes["perception.judge"] = judge
    config = FastEQAConfig.from_dict(saved["config"])
    return config.with_overrides(changes) if changes else config


def rejudge_run(
    out_dir: str | Path,
    judge: str | None = None,
    prompt: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    on_row: Callable[[str], None] | None = None,
    write_report: RunReportWriter | None = None,
) -> RejudgeOutcome:
    """Score the open answers of the run in ``out_dir`` with ``judge`` (a perception backend
    name; None: the run's own) and ``prompt`` (``default``, ``openeqa`` or a template file).
    ``on_row(label)`` is called after each open row. ConfigError for a directory that holds no run,
    a backend that cannot judge or a bad prompt; ModelResponseError when every judgment failed."""
    out = Path(out_dir)
    results = out / rundir.RESULTS_JSONL
    if not results.is_file():
        raise ConfigError(f"{out} is not a run directory (no {rundir.RESULTS_JSONL})")
    with rundir.RunLock(out):
        from fasteqa.perception.factory import build_judge

        config = judge_config(out, judge, overrides)
        scorer = judge_scorer(config, build_judge(config.perception), out, prompt)
        assert scorer is not None  # build_judge always returns a judge
        lines = rundir.read_results(results)
        new_lines = []
        for row in lines:
            if not is_open(row):
                new_lines.append(row)  # multiple choice: untouched
                continue
            new_lines.append(scorer.score_row(row))
            if on_row is not None:
                on_row(f"{row['question_id']}#{row.get('trial', 0)}")
        counts = dict(scorer.counts)
        if counts["failed"] and not (counts["judged"] or counts["cached"]):
            judged = [r.get("judge") or {} for r in new_lines]
            failed = [j["error"] for j in judged if j.get("source") == "failed"]
            raise ModelResponseError(
                f"the judge failed on all {counts['failed']} answers it was asked about, so {results} "
                f"was left as it was; first error: {failed[0]}"
            )
        n_open = sum(1 for r in lines if is_open(r))
        if n_open:
            rundir.rewrite_results(results, new_lines)
        rows, summary = finalize(out, write_report=write_report)
    provenance = scorer.setup.provenance("judge")
    provenance = {k: v for k, v in provenance.items() if k not in ("source", "error")}
    return RejudgeOutcome(out, rows, summary, n_open, counts, provenance)
