"""Evaluation metrics, exactly as in the paper's supplementary (docs/formats.md §4), as pure functions.

- SR = correct / N · 100 (multiple choice).
- Normalized steps (paper) = mean_i q_i / sqrt(S_i · γ_s): q_i steps taken (the steps counted
  toward the budget: spin views too under the default accounting), S_i the area the budget was
  computed from (m²: the row's ``budget_area_m2``, the navigable space's bounding box by default;
  ``navigable_area_m2`` for rows without it), γ_s the ratio between the squared step budget and
  the area. With the reference budget max_steps = 3·sqrt(S), γ_s = 9 and sqrt(S_i · γ_s) is the
  (unrounded) budget.
- Normalized steps (reference code) = mean over *successful* episodes of steps / max_steps.
- LLM Score (EXPRESS-Bench) = mean σ_i / 5 · 100; LLM-Match (OpenEQA) = mean (σ_i − 1) / 4 · 100;
  σ_i ∈ 1..5 from a judge, an unanswered question counts as σ = 1.
- E_path = mean δ_i · l_i / max(p_i, l_i) · 100 with δ = (σ−1)/4 (OpenEQA, A-EQA), σ/5
  (EXPRESS-Bench); l the ground-truth geodesic path length, p the agent's path length. For the
  procedural benchmark δ = 1/0 (correct) for multiple choice and (σ−1)/4 for open questions.
- Trials: K runs, mean ± std (population std, ddof = 0).

Which of them score a benchmark is its kind's metric family (``fasteqa.bench.registry``).
Every function returns None where the metric has no data.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from fasteqa.bench.registry import BENCHMARKS, benchmark_kind_of_rows, metric_family
from fasteqa.records import STAGES

DEFAULT_GAMMA_S = 9.0


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def success_rate(correct: Sequence[bool]) -> float | None:
    """SR = correct / N · 100."""
    return None if not correct else 100.0 * sum(bool(c) for c in correct) / len(correct)


def normalized_steps_paper(
    steps: Sequence[int], navigable_area_m2: Sequence[float], gamma_s: float = DEFAULT_GAMMA_S
) -> float | None:
    """mean_i q_i / sqrt(S_i · γ_s) over all episodes."""
    if len(steps) != len(navigable_area_m2):
        raise ValueError("steps and navigable_area_m2 must have the same length")
    return _mean([q / math.sqrt(s * gamma_s) for q, s in zip(steps, navigable_area_m2, strict=True)])


def normalized_steps_reference(
    steps: Sequence[int], max_steps: Sequence[int], correct: Sequence[bool]
) -> float | None:
    """The reference code's figure: mean of steps / max_steps over the successful episodes."""
    return _mean([q / m for q, m, c in zip(steps, max_steps, correct, strict=True) if c and m > 0])


def _sigma(s: int | float | None) -> float:
    """Unanswered (None) counts as σ = 1."""
    return 1.0 if s is None else float(s)


def llm_score(sigmas: Sequence[int | None]) -> float | None:
    """EXPRESS-Bench LLM Score = mean σ / 5 · 100 (None → σ = 1)."""
    return _mean([_sigma(s) / 5.0 * 100.0 for s in sigmas])


def llm_match(sigmas: Sequence[int | None]) -> float | None:
    """OpenEQA LLM-Match = mean (σ − 1) / 4 · 100 (None → σ = 1)."""
    return _mean([(_sigma(s) - 1.0) / 4.0 * 100.0 for s in sigmas])


def delta_open_eqa(sigma: int | None) -> float:
    return (_sigma(sigma) - 1.0) / 4.0


def delta_express(sigma: int | None) -> float:
    return _sigma(sigma) / 5.0


def e_path(
    deltas: Sequence[float], gt_path_length_m: Sequence[float], path_length_m: Sequence[float]
) -> float | None:
    """E_path = mean δ_i · l_i / max(p_i, l_i) · 100 (an episode with l = p = 0 has ratio 1)."""
    vals = []
    for d, ll, p in zip(deltas, gt_path_length_m, path_length_m, strict=True):
        denom = max(p, ll)
        vals.append(d * (ll / denom if denom > 0 else 1.0) * 100.0)
    return _mean(vals)


def trials_stats(values: Sequence[float]) -> dict[str, Any]:
    """{n, mean, std} of one metric over K trials (population std; std = 0 for one trial)."""
    vals = [float(v) for v in values if v is not None]
    if not vals:
        return {"n": 0, "mean": None, "std": None}
    mean = sum(vals) / len(vals)
    return {"n": len(vals), "mean": mean, "std": math.sqrt(sum((v - mean) ** 2 for v in vals) / len(vals))}


# ----------------------------------------------------------------------------- results rows


def _is_mc(row: Mapping[str, Any]) -> bool:
    return bool(row.get("choices"))


def _answered(row: Mapping[str, Any]) -> bool:
    pred = row.get("prediction")
    return not row.get("error") and pred is not None and str(pred).strip() != ""


def _sigmas(rows: Sequence[Mapping[str, Any]]) -> list[int | None] | None:
    """σ per row (None = unanswered → 1); None when an answered row has not been judged yet."""
    out: list[int | None] = []
    for r in rows:
        if r.get("llm_score") is not None:
            out.append(r["llm_score"] if _answered(r) else None)
        elif _answered(r):
            return None
        else:
            out.append(None)
    return out


def _open_metric(rows: Sequence[Mapping[str, Any]], family: str) -> float | None:
    sig = _sigmas(rows)
    if sig is None or not sig:
        return None
    return llm_score(sig) if family == "express" else llm_match(sig)


def _primary(rows: Sequence[Mapping[str, Any]], family: str) -> dict[str, float | None]:
    """The headline metric(s) of a group of rows: success_rate and/or llm_match / llm_score."""
    mc = [r for r in rows if _is_mc(r)]
    op = [r for r in rows if not _is_mc(r)]
    out: dict[str, float | None] = {}
    if family == "choice" or (family == "mixed" and mc):
        out["success_rate"] = success_rate([bool(r.get("correct")) for r in mc])
    if family == "openeqa" or (family == "mixed" and op):
        out["llm_match"] = _open_metric(op, "openeqa")
    if family == "express":
        out["llm_score"] = _open_metric(op, "express")
    return out


def _e_path_rows(rows: Sequence[Mapping[str, Any]], family: str) -> float | None:
    use = [r for r in rows if r.get("gt_path_length_m") is not None]  # p missing (an error): p = 0
    if not use or family == "choice":
        return None
    deltas = []
    for r in use:
        if family == "mixed" and _is_mc(r):
            deltas.append(1.0 if r.get("correct") else 0.0)
            continue
        if r.get("llm_score") is None and _answered(r):
            return None  # not judged yet
        sigma = r.get("llm_score") if _answered(r) else None
        deltas.append(delta_express(sigma) if family == "express" else delta_open_eqa(sigma))
    return e_path(
        deltas,
        [float(r["gt_path_length_m"]) for r in use],
        [float(r.get("path_length_m") or 0.0) for r in use],
    )


def by_category(
    rows: Sequence[Mapping[str, Any]], benchmark_kind: str, key: str | None = None
) -> dict[str, dict[str, Any]]:
    """{category: {n, success_rate | llm_match | llm_score}}. Groups by ``key``; by default by each
    row's ``label`` (the benchmark's own category) when it has one, else by ``category``."""
    groups: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        cat = r.get(key) if key else (r.get("label") or r.get("category"))
        groups[str(cat if cat is not None else "other")].append(r)
    family = metric_family(benchmark_kind)
    return {cat: {"n": len(g), **_primary(g, family)} for cat, g in sorted(groups.items())}


def _sum_counts(dicts: Iterable[Any]) -> dict[str, float]:
    total: dict[str, float] = defaultdict(float)
    for d in dicts:
        if isinstance(d, Mapping):
            for k, v in d.items():
                if isinstance(v, (int, float)):
                    total[k] += v
                elif isinstance(v, Mapping):  # {role: {calls, ...}}
                    for kk, vv in v.items():
                        if isinstance(vv, (int, float)):
                            total[f"{k}.{kk}"] += vv
    return {k: (int(v) if float(v).is_integer() else v) for k, v in sorted(total.items())}


def _headline(family: str, rows: Sequence[Mapping[str, Any]]) -> str:
    """The metric ``trials`` reports: mixed benchmarks use SR when they have multiple-choice rows."""
    if family == "mixed":
        return "success_rate" if any(_is_mc(r) for r in rows) else "llm_match"
    return {"choice": "success_rate", "express": "llm_score", "openeqa": "llm_match"}[family]


def summarize(
    rows: Sequence[Mapping[str, Any]], benchmark_kind: str, gamma_s: float = DEFAULT_GAMMA_S
) -> dict[str, Any]:
    """The ``summary.json`` of a run (docs/formats.md §2) from its ``results.jsonl`` rows.

    Rows with an ``error`` count in ``n_errors`` and as failures (wrong / unanswered, σ = 1).
    ``success_rate``, ``llm_match`` and ``llm_score`` are means over the trials (pooled when the
    trials have equal size); ``trials`` gives {n, mean, std} of the headline metric per trial.
    ``normalized_steps`` is the paper's (over the rows with an area: ``budget_area_m2``, else
    ``navigable_area_m2``) and ``normalized_steps_reference`` the reference code's;
    ``normalized_views`` is the paper's formula on the rows' ``views`` (depth views fused into the
    map) instead of their steps, and ``mean_path_length_m`` the metres walked per episode: they
    compare methods whose step means different things. ``step_time_s``
    is the paper's step time (Table 2): seconds per loop iteration (every step record, spin views
    included; parsing and the final answer excluded) from the rows' ``loop_time_s`` and
    ``frames``. A row's ``step_time_s`` dict holds the episode's seconds per stage, parse and answer
    included; ``mean_step_time_s`` and ``step_time_breakdown_s`` divide those by the counted
    steps over all episodes. ``model_calls`` and ``tokens`` are summed.
    Metrics that do not apply to the benchmark are null.
    """
    family = metric_family(benchmark_kind)
    by_trial: dict[int, list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        by_trial[int(r.get("trial", 0) or 0)].append(r)
    per_trial = [_primary(g, family) for _, g in sorted(by_trial.items())]

    def trial_mean(name: str) -> float | None:
        vals = [t.get(name) for t in per_trial]
        if not vals or any(v is None for v in vals):
            return None
        return sum(vals) / len(vals)

    headline = _headline(family, rows)
    steps_apply = family in ("choice", "mixed")  # normalized steps: multiple-choice benchmarks
    mc = [r for r in rows if _is_mc(r)]
    ns_paper = None
    with_area = [r for r in mc if _budget_area(r)]  # errored episodes have no area
    if with_area and steps_apply:
        ns_paper = normalized_steps_paper(
            [int(r.get("steps") or 0) for r in with_area],
            [float(_budget_area(r)) for r in with_area],
            gamma_s,
        )
    # Views fused into the map and metres walked compare across methods whose step differs
    # (3D-Mem: three views and 1 m; FAST-EQA: one view and 3 m): the same normalisation on views.
    with_views = [r for r in with_area if r.get("views") is not None]
    ns_views = None
    if with_views and steps_apply:
        ns_views = normalized_steps_paper(
            [int(r["views"]) for r in with_views], [float(_budget_area(r)) for r in with_views], gamma_s
        )
    walked = [float(r["path_length_m"]) for r in rows if r.get("path_length_m") is not None]
    ns_ref = None
    if mc and steps_apply:
        ns_ref = normalized_steps_reference(
            [int(r.get("steps") or 0) for r in mc],
            [int(r.get("max_steps") or 0) for r in mc],
            [bool(r.get("correct")) for r in mc],
        )

    iteration_time, mean_step, breakdown = _step_times(rows)
    tokens = [r.get("tokens") for r in rows]
    return {
        "n_episodes": len(rows),
        "n_errors": sum(1 for r in rows if r.get("error")),
        "success_rate": trial_mean("success_rate"),
        "normalized_steps": ns_paper,
        "normalized_steps_reference": ns_ref,
        "normalized_views": ns_views,
        "mean_path_length_m": _mean(walked),
        "llm_match": trial_mean("llm_match"),
        "llm_score": trial_mean("llm_score"),
        "e_path": _e_path_rows(rows, family),
        **_evidence(rows),
        "step_time_s": iteration_time,
        "mean_step_time_s": mean_step,
        "step_time_breakdown_s": breakdown,
        "by_category": by_category(rows, benchmark_kind),
        "trials": {**trials_stats([t.get(headline) for t in per_trial]), "metric": headline},
        "model_calls": _sum_counts(r.get("model_calls") for r in rows),
        "tokens": sum(t for t in tokens if isinstance(t, (int, float)))
        if any(isinstance(t, (int, float)) for t in tokens)
        else _sum_counts(tokens) or None,
        # Roles served by the simulator's ground truth in any episode: a run with any is an oracle run.
        "oracle_roles": list(dict.fromkeys(role for r in rows for role in r.get("oracle_roles") or ())),
        "served_models": served_models(rows),
        "fallbacks": fallback_counts(rows),
        "judge": judge_summary(rows, family),
    }


def summarize_rows(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``summary.json`` for a run's ``rows``: ``summarize`` under the benchmark kind the rows name
    (``registry.benchmark_kind_of_rows``)."""
    return summarize(list(rows), benchmark_kind_of_rows(rows))


def _evidence(rows: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    """``evidence_seen``: the share of the episodes whose evidence came into view (over the rows
    that know their evidence); ``first_evidence_step``: the mean step it first did, over those
    that saw it (compare runs on the questions both saw: a run that sees more hard cases has a
    later mean). Both null when no row knows its evidence."""
    known = [r for r in rows if r.get("evidence")]
    seen = [int(r["first_evidence_step"]) for r in known if r.get("first_evidence_step") is not None]
    return {
        "evidence_seen": len(seen) / len(known) if known else None,
        "first_evidence_step": sum(seen) / len(seen) if seen else None,
    }


def _step_times(rows: Sequence[Mapping[str, Any]]) -> tuple[float | None, float | None, dict | None]:
    """(seconds per loop iteration, all-stages seconds per counted step, that per stage)."""
    total_steps = sum(int(r.get("steps") or 0) for r in rows)
    times = [r.get("step_time_s") or {} for r in rows]
    mean_step = breakdown = None
    if total_steps > 0 and any(t for t in times):
        mean_step = sum(float(t.get("total", 0.0)) for t in times) / total_steps
        parts = sorted({k for t in times for k in t if k != "total"} | set(STAGES))
        breakdown = {p: sum(float(t.get(p, 0.0)) for t in times) / total_steps for p in parts}
    timed = [r for r in rows if r.get("loop_time_s") is not None and r.get("frames")]
    iteration_time = (
        sum(float(r["loop_time_s"]) for r in timed) / sum(int(r["frames"]) for r in timed) if timed else None
    )
    return iteration_time, mean_step, breakdown


def _budget_area(row: Mapping[str, Any]) -> float | None:
    """The area a row's step budget came from (older rows: the navigable area)."""
    return row.get("budget_area_m2") or row.get("navigable_area_m2")


def served_models(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[str]]:
    """{role: [model ids the servers reported]} over the rows (row key ``served_models``)."""
    out: dict[str, list[str]] = {}
    for r in rows:
        for role, ids in (r.get("served_models") or {}).items():
            acc = out.setdefault(role, [])
            acc.extend(i for i in ids if i not in acc)
    return {role: sorted(ids) for role, ids in sorted(out.items())}


def fallback_counts(rows: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """{kind: count} of the model fallbacks over the rows' ``fallbacks`` {role: {kind: n}}, plus
    ``judge_failed``: open answers whose judge gave no rating (scored σ = 1)."""
    out: dict[str, int] = {}
    for r in rows:
        for kinds in (r.get("fallbacks") or {}).values():
            for kind, n in kinds.items():
                out[kind] = out.get(kind, 0) + int(n)
        judge = r.get("judge")
        if isinstance(judge, Mapping) and judge.get("source") == "failed":
            out["judge_failed"] = out.get("judge_failed", 0) + 1
    return dict(sorted(out.items()))


# What the open-answer metric is called, by metric family and judge kind: only a model judge's
# score is an LLM-Match (LLM score); a lexical judge's is a lexical match (lexical score).
_LABELS = {
    "openeqa": {"lexical": "lexical match", "model": "LLM-Match", "mixed": "mixed-judge match"},
    "express": {"lexical": "lexical score", "model": "LLM score", "mixed": "mixed-judge score"},
}


def open_metric_label(kind: str | None, family: str = "openeqa") -> str:
    """The name of the open-answer metric scored by judges of ``kind`` (lexical, model, mixed;
    None: not recorded)."""
    labels = _LABELS["express" if family == "express" else "openeqa"]
    if kind in labels:
        return labels[kind]
    return ("score" if family == "express" else "match") + " (judge not recorded)"


def judge_summary(rows: Sequence[Mapping[str, Any]], family: str) -> dict[str, Any] | None:
    """Who scored the open answers (row key ``judge``): ``label`` (the metric's name), ``kind``
    (lexical, model, mixed or None), ``judges`` [{backend, kind, prompt, prompt_sha256, n}],
    ``n_judged``, ``n_unanswered``, ``n_failed`` and ``n_unscored``; None without open rows."""
    open_rows = [r for r in rows if not _is_mc(r) and r.get("answer") is not None]
    if not open_rows:
        return None
    judges: dict[tuple, int] = defaultdict(int)
    sources: dict[str, int] = defaultdict(int)
    for r in open_rows:
        j = r.get("judge")
        if not isinstance(j, Mapping):
            sources["unscored" if r.get("llm_score") is None else "unrecorded"] += 1
            continue
        judges[(j.get("backend"), j.get("kind"), j.get("prompt"), j.get("prompt_sha256"))] += 1
        sources[str(j.get("source"))] += 1
    kinds = {k[1] for k in judges} | ({None} if sources["unrecorded"] else set())
    kind = None if not kinds or kinds == {None} else kinds.pop() if len(kinds) == 1 else "mixed"
    return {
        "label": open_metric_label(kind, family),
        "kind": kind,
        "judges": [
            {"backend": b, "kind": k, "prompt": p, "prompt_sha256": h, "n": n}
            for (b, k, p, h), n in sorted(judges.items(), key=lambda kv: str(kv[0]))
        ],
        "n_judged": sources["judge"],
        "n_unanswered": sources["unanswered"],
        "n_failed": sources["failed"],
        "n_unscored": sources["unscored"],
    }


def __getattr__(name: str) -> Any:
    # Derived from the benchmark registry (so plugin kinds are included); kept for importers.
    if name == "BENCHMARK_KINDS":
        return BENCHMARKS.names()
    if name == "MULTIPLE_CHOICE_KINDS":
        return tuple(s.name for s in BENCHMARKS if s.metric == "choice")
    if name == "OPEN_KINDS":
        return tuple(s.name for s in BENCHMARKS if s.metric in ("openeqa", "express"))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
