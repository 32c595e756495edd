"""One table row per run (``fasteqa compare``): label, preset, benchmark, episodes, the headline
metric (SR, LLM-Match or LLM score) ± its std over trials, both normalized-steps figures, E_path,
step time and whether ground truth served any role; per-category columns on request.

Values are summary.json's as they are (CSV keeps every digit; Markdown, LaTeX and HTML round
for display). LaTeX output is a ``table`` float with a base-LaTeX ``tabular`` (no packages),
every special character escaped and ASCII only.
"""

from __future__ import annotations

import csv
import io
import unicodedata
from collections.abc import Mapping, Sequence
from typing import Any

from fasteqa.errors import ConfigError
from fasteqa.tables.runs import METRIC_NAMES, RunInfo

FORMATS = ("md", "csv", "latex", "html")
# (key, title, digits) of the numeric columns after the headline metric.
NUMBER_COLUMNS = (
    ("normalized_steps", "norm. steps", 3),
    ("normalized_steps_reference", "norm. steps (ref.)", 3),
    ("e_path", "E_path", 1),
    ("first_evidence_step", "first evidence (step)", 1),
    ("step_time_s", "step time (s)", 3),
)
NONE_TEXT = "—"


def run_record(run: RunInfo, categories: Sequence[str] = ()) -> dict[str, Any]:
    """The raw values of a run's row (the CSV row; the other formats round them)."""
    s = run.summary
    record: dict[str, Any] = {
        "run": run.label,
        "preset": run.preset,
        "benchmark": run.benchmark,
        "n": s.get("n_episodes"),
        "metric": run.metric,
        "score": run.score,
        "std": run.std,
        "trials": run.n_trials,
        **{key: s.get(key) for key, _, _ in NUMBER_COLUMNS},
        "oracle": oracle_text(run.oracle_roles),
        "oracle_roles": " ".join(run.oracle_roles or []),
    }
    by_cat = s.get("by_category") or {}
    for cat in categories:
        record[f"category:{cat}"] = category_value(by_cat.get(cat))
    return record


def category_value(entry: Mapping[str, Any] | None) -> float | None:
    """The headline value of one ``by_category`` entry (SR, else LLM-Match, else LLM score)."""
    if not entry:
        return None
    for key in METRIC_NAMES:
        if entry.get(key) is not None:
            return float(entry[key])
    return None


def oracle_text(roles: Sequence[str] | None) -> str:
    return "?" if roles is None else ("ORACLE" if roles else "no")


def all_categories(runs: Sequence[RunInfo]) -> list[str]:
    return sorted({str(c) for r in runs for c in (r.summary.get("by_category") or {})})


def fmt(value: Any, digits: int) -> str:
    return NONE_TEXT if value is None else f"{float(value):.{digits}f}"


def score_text(record: Mapping[str, Any], pm: str = " ± ") -> str:
    """``76.0 ± 1.5`` (the std over trials; ``—`` when there is none)."""
    if record["score"] is None:
        return NONE_TEXT
    std = NONE_TEXT if record["std"] is None else f"{record['std']:.1f}"
    return f"{record['score']:.1f}{pm}{std}"


def display_table(
    runs: Sequence[RunInfo], categories: bool = False
) -> tuple[list[str], list[list[str]], list[dict[str, Any]]]:
    """(header, rows of display strings, raw records) shared by the Markdown, LaTeX and HTML tables."""
    cats = all_categories(runs) if categories else []
    records = [run_record(r, cats) for r in runs]
    metrics = {rec["metric"] for rec in records}
    one_metric = len(metrics) == 1
    score_title = (METRIC_NAMES.get(next(iter(metrics)), "score") if one_metric else "score") + " ± std"
    header = ["run", "preset", "benchmark", "n", score_title, "trials"]
    header += [title for _, title, _ in NUMBER_COLUMNS] + ["oracle"] + cats
    rows = []
    for rec in records:
        score = score_text(rec)
        if not one_metric:
            score = f"{METRIC_NAMES.get(rec['metric'], rec['metric'])} {score}"
        row = [rec["run"], rec["preset"], rec["benchmark"], str(rec["n"]), score, str(rec["trials"])]
        row += [fmt(rec[key], digits) for key, _, digits in NUMBER_COLUMNS]
        row += [rec["oracle"]] + [fmt(rec[f"category:{c}"], 1) for c in cats]
        rows.append(row)
    return header, rows, records


def oracle_note(runs: Sequence[RunInfo]) -> str | None:
    """The footnote of a table with oracle runs (None when there is none)."""
    oracle = [r for r in runs if r.is_oracle]
    if not oracle:
        return None
    roles = list(dict.fromkeys(role for r in oracle for role in r.oracle_roles or ()))
    return (
        f"ORACLE: in {len(oracle)} of {len(runs)} runs ground truth (the semantic backend) served "
        f"roles: {', '.join(roles)}; their figures do not measure models."
    )


def markdown(header: Sequence[str], rows: Sequence[Sequence[str]], note: str | None = None) -> str:
    def cell(text: str) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" if i < 3 else "---:" for i in range(len(header))) + "|")
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    if note:
        lines += ["", note]
    return "\n".join(lines) + "\n"


def to_csv(records: Sequence[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    if records:
        writer = csv.DictWriter(buf, fieldnames=list(records[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in r.items()} for r in records)
    return buf.getvalue()


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}
_LATEX_UNICODE = {"±": r"$\pm$", "—": "---", "–": "--", "λ": r"$\lambda$", "σ": r"$\sigma$", "≥": r"$\geq$"}


def latex_escape(text: str) -> str:
    """Text as LaTeX source: the ten special characters escaped, a few symbols as math, any
    other non-ASCII character reduced to ASCII (dropped when it has no ASCII form)."""
    out = []
    for ch in str(text):
        if ch in _LATEX_SPECIAL:
            out.append(_LATEX_SPECIAL[ch])
        elif ch in _LATEX_UNICODE:
            out.append(_LATEX_UNICODE[ch])
        elif ord(ch) < 128:
            out.append(ch)
        else:
            out.append(unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode("ascii"))
    return "".join(out)


def latex(header: Sequence[str], rows: Sequence[Sequence[str]], caption: str, note: str | None = None) -> str:
    """A ``table`` float around a ``tabular``: text columns left, numbers right."""
    spec = "".join("l" if i < 3 else "r" for i in range(len(header)))
    lines = [
        "\\begin{table}[t]",
        "\\centering",
        f"\\begin{{tabular}}{{{spec}}}",
        "\\hline",
        " & ".join(latex_escape(h) for h in header) + " \\\\",
        "\\hline",
    ]
    lines += [" & ".join(latex_escape(c) for c in r) + " \\\\" for r in rows]
    lines += ["\\hline", "\\end{tabular}"]
    text = caption + (f" {note}" if note else "")
    lines += [f"\\caption{{{latex_escape(text)}}}", "\\end{table}"]
    return "\n".join(lines) + "\n"


def render(runs: Sequence[RunInfo], fmt_name: str, categories: bool = False, title: str = "") -> str:
    """The comparison table of ``runs`` in ``fmt_name`` (one of ``FORMATS``)."""
    if fmt_name not in FORMATS:
        raise ConfigError(f"unknown --format {fmt_name!r}; valid: {', '.join(FORMATS)}")
    if not runs:
        raise ConfigError("compare needs at least one run directory")
    header, rows, records = display_table(runs, categories)
    note = oracle_note(runs)
    if fmt_name == "csv":
        return to_csv(records)
    if fmt_name == "md":
        return markdown(header, rows, note)
    if fmt_name == "latex":
        return latex(header, rows, title or f"Comparison of {len(runs)} runs.", note)
    from fasteqa.tables.pages import compare_page

    return compare_page(runs, header, rows, records, note, title or "Run comparison")
