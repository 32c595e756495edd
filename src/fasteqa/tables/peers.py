"""The two tables of ``fasteqa ablate --suite peers``: the methods of the paper's Table 1 on the
shared stack (same houses, maps, perception and accounting), in the layout of its Table 1
(success, efficiency) and its Table 2 (cost per step).

What one step is differs per method (``STEP_DEFINITIONS``), so besides each method's own steps the
first table normalises the depth views fused into the map (``normalized_views``) and reports the
metres walked; those compare across methods where steps do not. Per-step figures of the second
table are over each method's own counted steps, from the rows of ``results.jsonl``: model calls
and the images shown to them (``model_images``), without the question's parse and the final
answer; prompt tokens as the model servers reported them (0 where no language model served a
call: the oracle and the learned backend); and the agent's own seconds (mapping and planning),
without the model stages (perception, reasoning) and without the simulator's rendering.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from fasteqa import rundir
from fasteqa.tables.compare import NONE_TEXT
from fasteqa.tables.runs import RunInfo

STEP_DEFINITIONS = {
    "fast-eqa": "a waypoint (<= 3 m) or a turn; 1 view",
    "fbe": "a waypoint (<= 3 m) or a turn; 1 view",
    "explore-eqa": "a waypoint (<= 3 m) or a turn; 1 view",
    "fine-eqa": "a waypoint, a goal point or a 30° turn; 1 view (512², hfov 90)",
    "3d-mem": "<= 1 m; 3 views (7 at step 0) + 1 glimpse per new frontier",
    "blind": "none (answers at the start)",
}
"""What one counted step of each method is (docs/deviations.md)."""

PAPER_STEP_TIME_S = {"fast-eqa": 2.54, "explore-eqa": 4.90, "fine-eqa": 2.94, "3d-mem": 14.53}
"""Seconds per step of the paper's step-time table (one H100, model calls included)."""

NOT_PER_STEP = ("parser", "answer")
"""Calls made once per question (the parse, the final answer): left out of the per-step figures."""

NO_STEP = "n/a (no step)"
NO_E_PATH = "n/a (no path length)"


def _fmt(value: float | None, digits: int, none: str = NONE_TEXT) -> str:
    return none if value is None else f"{value:.{digits}f}"


def per_step_costs(rows: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    """Per counted step over ``rows``: ``calls`` and ``images`` (parse and final answer left out),
    ``prompt_tokens``, ``agent_s`` (mapping + planning) and ``render_s``; all None without a
    counted step (blind). Rows with an error are left out."""
    ok = [r for r in rows if not r.get("error")]
    steps = sum(int(r.get("steps") or 0) for r in ok)
    if steps == 0:
        return dict.fromkeys(("calls", "images", "prompt_tokens", "agent_s", "render_s"))

    def counted(key: str) -> float:
        return sum(n for r in ok for role, n in (r.get(key) or {}).items() if role not in NOT_PER_STEP)

    def stages(*names: str) -> float:
        return sum(float((r.get("step_time_s") or {}).get(n, 0.0)) for r in ok for n in names)

    tokens = sum(int((r.get("tokens") or {}).get("prompt", 0) or 0) for r in ok)
    return {
        "calls": counted("model_calls") / steps,
        "images": counted("model_images") / steps,
        "prompt_tokens": tokens / steps,
        "agent_s": stages("mapping", "planning") / steps,
        "render_s": stages("render") / steps,
    }


def _mean(rows: Sequence[Mapping[str, Any]], key: str) -> float | None:
    vals = [float(r[key]) for r in rows if r.get(key) is not None and not r.get("error")]
    return sum(vals) / len(vals) if vals else None


def table1_row(label: str, preset: str, info: RunInfo, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    s = info.summary
    score = NONE_TEXT if info.score is None else f"{info.score:.1f} ± {_fmt(info.std, 1)}"
    return [
        label,
        STEP_DEFINITIONS.get(preset, NONE_TEXT),
        score,
        str(int(s.get("n_episodes") or 0)),
        str(int(s.get("n_errors") or 0)),
        _fmt(_mean(rows, "steps"), 1),
        _fmt(s.get("normalized_steps"), 3),
        _fmt(_mean(rows, "views"), 1),
        _fmt(s.get("normalized_views"), 3),
        _fmt(s.get("mean_path_length_m"), 1),
        _fmt(s.get("first_evidence_step"), 1, "n/a (never seen)"),
        NO_E_PATH if s.get("e_path") is None else f"{s['e_path']:.1f}",
    ]


TABLE1_HEADER = [
    "method", "one step =", "SR ± std", "n", "errors", "steps / episode", "norm. steps",
    "views / episode", "norm. views", "path (m)", "first evidence (step)", "E_path",
]  # fmt: skip
TABLE2_HEADER = [
    "method", "model calls / step", "images / step", "prompt tokens / step",
    "agent s / step (no model time)", "render s / step", "paper s / step (H100, with models)",
]  # fmt: skip


def table2_row(label: str, preset: str, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    c = per_step_costs(rows)
    paper = PAPER_STEP_TIME_S.get(preset)
    return [
        label,
        _fmt(c["calls"], 2, NO_STEP),
        _fmt(c["images"], 2, NO_STEP),
        _fmt(c["prompt_tokens"], 0, NO_STEP),
        _fmt(c["agent_s"], 4, NO_STEP),
        _fmt(c["render_s"], 4, NO_STEP),
        _fmt(paper, 2),
    ]


def peer_tables(
    labelled: Sequence[tuple[str, str, RunInfo | None]],
) -> tuple[list[list[str]], list[list[str]]]:
    """(Table 1 rows, Table 2 rows) for ``(label, preset, run or None)``; a run not done yet
    shows "not run" in every cell."""
    t1, t2 = [], []
    for label, preset, info in labelled:
        if info is None:
            step = STEP_DEFINITIONS.get(preset, NONE_TEXT)
            t1.append([label, step, *["not run"] * (len(TABLE1_HEADER) - 2)])
            t2.append([label, *["not run"] * (len(TABLE2_HEADER) - 1)])
            continue
        rows = rundir.load_rows(info.path)
        t1.append(table1_row(label, preset, info, rows))
        t2.append(table2_row(label, preset, rows))
    return t1, t2


NOTES = (
    "Steps are each method's own (one step = column); norm. steps is the paper's normalisation of "
    "them, norm. views the same on the depth views fused into the map. Per step: over the counted "
    "steps, the parse and the final answer left out; agent seconds are mapping and planning (no "
    "model stage, no rendering). Prompt tokens are the servers' counts (0: no language model "
    "served a call). E_path weighs each answer's score (multiple choice: right or wrong; open: the "
    "judge's) by the shortest path over the longer of it and the path walked. The paper's seconds "
    "per step are its step-time table (one H100, with its models)."
)
"""The footnote of the two tables."""
