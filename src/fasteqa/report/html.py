"""Small HTML helpers shared by the run and episode reports. Everything passed in as text is
escaped here; callers only pass markup they built themselves through ``raw`` arguments."""

from __future__ import annotations

from collections.abc import Sequence
from html import escape
from typing import Any

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:24px auto;max-width:1200px;
color:#1e293b;padding:0 16px;background:#fff}
h1{font-size:22px;margin:8px 0}h2{font-size:18px;margin:24px 0 8px;border-bottom:1px solid #e2e8f0;
padding-bottom:4px}h3{font-size:15px;margin:14px 0 6px}
table{border-collapse:collapse;font-size:13px;margin:6px 0}
td,th{border:1px solid #e2e8f0;padding:4px 8px;text-align:left;vertical-align:top}
th{background:#f1f5f9;font-weight:600}tr:nth-child(even) td{background:#fafbfc}
table.kv th{width:230px}td.num{text-align:right;font-variant-numeric:tabular-nums}
.ok{background:#16a34a}.bad{background:#dc2626}.na{background:#64748b}
.badge{color:#fff;border-radius:4px;padding:1px 7px;font-size:12px;font-weight:600;vertical-align:middle}
.err{color:#b91c1c}.muted{color:#64748b}
pre{white-space:pre-wrap;background:#f8fafc;border:1px solid #e2e8f0;padding:8px;font-size:12px;
max-height:320px;overflow:auto}
.row{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start}
figure{margin:0;font-size:11px;color:#475569}
figure img{display:block;width:224px;border:1px solid #cbd5e1}
figure.small img{width:112px}img.map{width:420px;border:1px solid #cbd5e1}
img.view{width:320px}img.gif{max-width:100%;border:1px solid #cbd5e1}
.chip{display:inline-block;background:#f1f5f9;border-radius:10px;padding:1px 8px;font-size:11px;margin:2px}
.legend .lg{display:inline-block;margin-right:12px;font-size:12px}
.legend i{display:inline-block;width:12px;height:12px;margin-right:4px;border:1px solid #94a3b8;
vertical-align:middle}.ctl{margin:8px 0}#slider{width:60%}
td.q{max-width:360px}td.pred{max-width:240px;overflow-wrap:anywhere}
"""


def page(title: str, body_html: str, script: str = "") -> str:
    """A complete, self-contained HTML document (inline CSS and script, no network)."""
    js = f"<script>{script}</script>" if script else ""
    return (
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{escape(title)}</title><style>{CSS}</style></head><body>{body_html}{js}</body></html>\n"
    )


def num(value: Any, unit: str = "", digits: int = 2) -> str:
    """A number formatted for display ("-" for None)."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return f"{value}{unit}"
    try:
        return f"{float(value):.{digits}f}{unit}"
    except (TypeError, ValueError):
        return str(value)


def badge(correct: Any, llm_score: Any = None) -> str:
    if correct is True:
        return "<span class='badge ok'>correct</span>"
    if correct is False:
        return "<span class='badge bad'>wrong</span>"
    if llm_score is not None:
        return f"<span class='badge na'>σ = {escape(str(llm_score))}</span>"
    return "<span class='badge na'>n/a</span>"


def oracle_badge(oracle_roles: Any) -> str:
    """The run report's provenance badge: which roles the simulator's ground truth served."""
    if oracle_roles is None:
        return "<p><span id='oracle-badge' class='badge na'>oracle roles not recorded</span></p>"
    if not oracle_roles:
        return "<p><span id='oracle-badge' class='badge ok'>no oracle role</span></p>"
    roles = ", ".join(escape(str(r)) for r in oracle_roles)
    return (
        f"<p><span id='oracle-badge' class='badge bad'>ORACLE RUN</span> "
        f"ground truth (the semantic backend) served: {roles}</p>"
    )


def kv_table(rows: Sequence[tuple[str, Any]], cls: str = "kv") -> str:
    """Two-column table; values escaped."""
    body = "".join(
        f"<tr><th>{escape(k)}</th><td>{escape(str(v)) if v is not None else '-'}</td></tr>" for k, v in rows
    )
    return f"<table class='{cls}'>{body}</table>"


def table(
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    raw_columns: Sequence[int] = (),
    numeric_columns: Sequence[int] = (),
    attrs: str = "",
) -> str:
    """A table; cells escaped except in ``raw_columns`` (markup built by the caller)."""
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    lines = []
    for r in rows:
        cells = []
        for j, v in enumerate(r):
            text = v if j in raw_columns else escape("-" if v is None else str(v))
            cls = " class='num'" if j in numeric_columns else ""
            cells.append(f"<td{cls}>{text}</td>")
        lines.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table {attrs}><thead><tr>{head}</tr></thead><tbody>{''.join(lines)}</tbody></table>"


def bar_chart_svg(
    items: Sequence[tuple[str, float]],
    unit: str = "",
    max_value: float | None = None,
    width: int = 520,
    bar_h: int = 20,
    color: str = "#2563eb",
    svg_id: str = "",
) -> str:
    """Horizontal bar chart as inline SVG; labels escaped."""
    if not items:
        return "<p class='muted'>no data</p>"
    top = max_value if max_value is not None else max((v for _, v in items), default=0.0) or 1.0
    label_w, value_w = 150, 90
    plot_w = width - label_w - value_w
    h = len(items) * (bar_h + 6) + 6
    parts = [
        f"<svg xmlns='http://www.w3.org/2000/svg' width='{width}' height='{h}' role='img'"
        f"{f' id={chr(39)}{svg_id}{chr(39)}' if svg_id else ''}>"
    ]
    for i, (label, v) in enumerate(items):
        y = 6 + i * (bar_h + 6)
        w = max(0.0, plot_w * (v / top if top else 0.0))
        parts.append(
            f"<text x='{label_w - 6}' y='{y + bar_h * 0.7:.1f}' text-anchor='end' font-size='12' "
            f"fill='#334155'>{escape(label)}</text>"
        )
        parts.append(f"<rect x='{label_w}' y='{y}' width='{w:.1f}' height='{bar_h}' fill='{color}' rx='2'/>")
        parts.append(
            f"<text x='{label_w + w + 4:.1f}' y='{y + bar_h * 0.7:.1f}' font-size='12' "
            f"fill='#0f172a'>{escape(num(v, unit, 1))}</text>"
        )
    parts.append("</svg>")
    return "".join(parts)


def stacked_bar_svg(
    parts: Sequence[tuple[str, float]], unit: str = "s", width: int = 640, svg_id: str = ""
) -> str:
    """One stacked horizontal bar with a legend (e.g. the step-time breakdown); labels escaped."""
    palette = ["#2563eb", "#16a34a", "#f59e0b", "#db2777", "#7c3aed", "#0891b2", "#64748b"]
    total = sum(max(0.0, v) for _, v in parts)
    if total <= 0:
        return "<p class='muted'>no timing data</p>"
    h_bar, legend_h = 28, 20 * ((len(parts) + 2) // 3)
    svg = [
        f"<svg xmlns='http://www.w3.org/2000/svg' width='{width}' height='{h_bar + 12 + legend_h}' role='img'"
        f"{f' id={chr(39)}{svg_id}{chr(39)}' if svg_id else ''}>"
    ]
    x = 0.0
    for i, (label, v) in enumerate(parts):
        w = width * max(0.0, v) / total
        svg.append(
            f"<rect x='{x:.1f}' y='0' width='{w:.1f}' height='{h_bar}' fill='{palette[i % len(palette)]}'>"
            f"<title>{escape(label)}: {escape(num(v, ' ' + unit, 1))}</title></rect>"
        )
        x += w
    for i, (label, v) in enumerate(parts):
        lx, ly = (i % 3) * (width // 3), h_bar + 12 + (i // 3) * 20
        svg.append(
            f"<rect x='{lx}' y='{ly}' width='12' height='12' fill='{palette[i % len(palette)]}'/>"
            f"<text x='{lx + 16}' y='{ly + 10}' font-size='12' fill='#334155'>{escape(label)} "
            f"{escape(num(v, ' ' + unit, 1))} ({100 * max(0.0, v) / total:.0f}%)</text>"
        )
    svg.append("</svg>")
    return "".join(svg)
