"""``fasteqa ablate``: every preset of an ablation suite evaluated into ``DIR/<preset>/`` by the
same runner as ``fasteqa eval``, and the suite's table in the paper's layout (``DIR/table.md``,
``DIR/table.html``) with the paper's published numbers beside ours.

Resumable like ``fasteqa eval``: a preset whose run is complete is skipped without being
touched, a half-finished one resumes (its finished episodes are kept), and the tables are
rewritten after each preset, so an interrupted suite leaves a table of what is done. Every
preset's folder is checked before the first episode runs, so a folder holding another
configuration stops the command at once. Two presets with the same resolved configuration (``k3``
and ``fast-eqa``) run once: the later one's row shows the earlier one's run.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fasteqa import rundir
from fasteqa.errors import ConfigError
from fasteqa.rundir.files import write_text_atomic
from fasteqa.tables import pages
from fasteqa.tables.compare import NONE_TEXT, markdown, oracle_note
from fasteqa.tables.paper import paper_numbers
from fasteqa.tables.runs import METRIC_NAMES, RunInfo, load_run
from fasteqa.tables.suites import Suite, get_suites, suite_presets

TABLE_MD = "table.md"
TABLE_HTML = "table.html"


@dataclass(frozen=True)
class PresetRun:
    preset: str
    out_dir: Path
    """Where its episodes are (the earlier preset's folder when ``same_as`` is set)."""
    same_as: str | None = None
    """An earlier preset of the suite with the same resolved configuration."""


@dataclass(frozen=True)
class AblateOutcome:
    out_dir: Path
    runs: list[PresetRun]
    ran: list[str]
    """Presets this call ran (or resumed)."""
    skipped: list[str]
    """Presets whose run was already complete."""
    tables: tuple[Path, Path]


def plan_presets(out: Path, presets: Sequence[str], configs: Mapping[str, Any]) -> list[PresetRun]:
    """One ``PresetRun`` per preset; a configuration seen before reuses that preset's folder."""
    runs, seen = [], {}
    for p in presets:
        if p not in configs:
            raise ConfigError(f"no configuration given for preset {p!r}")
        key = repr(configs[p].to_dict())
        if key in seen:
            runs.append(PresetRun(p, out / seen[key], same_as=seen[key]))
        else:
            seen[key] = p
            runs.append(PresetRun(p, out / p))
    return runs


def run_ablation(
    benchmark: str,
    out_dir: str | Path,
    suite: str,
    configs: Mapping[str, Any],
    options: Any,
    say: Callable[[str], None] = lambda text: None,
    progress: Callable[[str], Any] | None = None,
    questions: Sequence[Any] | None = None,
    simulator: Any = None,
) -> AblateOutcome:
    """Run (or resume) every preset of ``suite`` on ``benchmark`` into ``out_dir/<preset>/``.

    ``configs``: {preset: FastEQAConfig} for every preset of the suite (the command line builds
    them from the preset and its own overrides); ``options``: the ``EvalOptions`` of every run.
    ``say`` gets one line per preset; ``progress(preset)`` returns that run's ``Progress``.
    """
    from fasteqa.bench import load_benchmark
    from fasteqa.runner.evaluation import plan_evaluation, run_evaluation

    out = Path(out_dir)
    suites = get_suites(suite)
    runs = plan_presets(out, suite_presets(suites), configs)
    questions = load_benchmark(benchmark) if questions is None else questions
    plans = {}
    for r in runs:  # every folder is checked before anything runs
        if r.same_as is None:
            plans[r.preset] = plan = plan_evaluation(
                benchmark, r.out_dir, configs[r.preset], options, questions=questions, simulator=simulator
            )
            if plan.conflict:
                raise ConfigError(
                    f"{r.out_dir} holds a run with another configuration ({plan.conflict}); "
                    "choose another --out or remove that folder"
                )
    expected = next(iter(plans.values())).n_episodes
    ran, skipped = [], []
    for i, r in enumerate(runs, 1):
        head = f"[{i}/{len(runs)}] {r.preset}"
        if r.same_as is not None:
            say(f"{head}: same configuration as {r.same_as}; its row shows {r.out_dir}")
            continue
        plan = plans[r.preset]
        if plan.n_done == plan.n_episodes and (r.out_dir / rundir.SUMMARY_JSON).exists():
            say(f"{head}: done ({plan.n_episodes} episodes in {r.out_dir}), skipped")
            skipped.append(r.preset)
            continue
        resumed = f", resuming ({plan.n_done} already done)" if plan.n_done else ""
        say(f"{head}: {plan.n_episodes - plan.n_done} episodes into {r.out_dir}{resumed}")
        run_evaluation(
            benchmark,
            r.out_dir,
            configs[r.preset],
            options,
            progress=progress(r.preset) if progress else None,
            questions=questions,
            simulator=simulator,
        )
        ran.append(r.preset)
        write_tables(out, suites, runs, benchmark, expected)
    tables = write_tables(out, suites, runs, benchmark, expected)
    return AblateOutcome(out, runs, ran, skipped, tables)


def _load(r: PresetRun) -> RunInfo | None:
    if not (r.out_dir / rundir.SUMMARY_JSON).exists():
        return None
    return load_run(r.out_dir, label=r.preset)


def suite_rows(
    suite: Suite, runs: Sequence[PresetRun], expected: int
) -> tuple[
    list[str], list[list[str]], list[tuple[str, float | None]], list[tuple[str, float | None]], list[RunInfo]
]:
    """(header, display rows, our scores, the paper's, the loaded runs) of one suite's table."""
    paper = paper_numbers()
    by_preset = {r.preset: r for r in runs}
    infos: list[RunInfo] = []
    rows, ours, theirs = [], [], []
    metric = METRIC_NAMES.get(paper.metric, paper.metric)
    for row in suite.rows:
        info = _load(by_preset[row.preset])
        published = paper.value(suite.name, row.preset)
        score = std = None
        cells = [row.label, row.preset]
        if info is None:
            cells += ["not run", NONE_TEXT, NONE_TEXT, NONE_TEXT, NONE_TEXT, NONE_TEXT]
        else:
            infos.append(info)
            score, std = info.score, info.std
            n = int(info.summary.get("n_episodes") or 0)
            text = (
                NONE_TEXT
                if score is None
                else f"{score:.1f} ± " + (NONE_TEXT if std is None else f"{std:.1f}")
            )
            if n < expected:
                text += f" (partial: {n} of {expected} episodes)"
            s = info.summary
            steps, first, t = s.get("normalized_steps"), s.get("first_evidence_step"), s.get("step_time_s")
            cells += [
                text,
                str(info.n_trials),
                str(n),
                NONE_TEXT if steps is None else f"{steps:.3f}",
                NONE_TEXT if first is None else f"{first:.1f}",
                NONE_TEXT if t is None else f"{t:.3f}",
            ]
        cells.append(NONE_TEXT if published is None else f"{published:g}")
        rows.append(cells)
        ours.append((row.label, score))
        theirs.append((row.label, published))
    ran = {info.metric for info in infos}
    ours_metric = METRIC_NAMES.get(next(iter(ran)), "score") if len(ran) == 1 else "score"
    header = [
        suite.setting,
        "preset",
        f"{ours_metric} ± std (this run)",
        "trials",
        "n",
        "norm. steps",
        "first evidence (step)",
        "step time (s)",
    ]
    header.append(f"{metric} (paper, {paper.benchmark})")
    return header, rows, ours, theirs, infos


def write_tables(
    out: Path, suites: Sequence[Suite], runs: Sequence[PresetRun], benchmark: str, expected: int
) -> tuple[Path, Path]:
    """Write ``table.md`` and ``table.html`` for ``suites`` from the runs done so far."""
    paper = paper_numbers()
    md, sections = [], []
    for suite in suites:
        if suite.layout == "peers":
            text, html = _peers_section(suite, runs, benchmark)
            md.append(text)
            sections.append(html)
            continue
        header, rows, ours, theirs, infos = suite_rows(suite, runs, expected)
        notes = [n for n in [oracle_note(infos)] if n]
        notes.append(f"Benchmark: {benchmark}; std over the trials of each run (population std).")
        notes.append(f"Paper: {paper.citation}; {paper.benchmark}. {NONE_TEXT}: no published number.")
        md += [f"## {suite.title}", "", markdown(header, rows), *[f"{n}\n" for n in notes]]
        sections.append(
            pages.suite_section(
                suite.title, suite.name, header, rows, ours, theirs, notes, bool(oracle_note(infos))
            )
        )
    write_text_atomic(out / TABLE_MD, "\n".join(md))
    title = " / ".join(s.title for s in suites) if len(suites) == 1 else "Ablation suites"
    write_text_atomic(out / TABLE_HTML, pages.page(title, "".join(sections)))
    return out / TABLE_MD, out / TABLE_HTML


def _peers_section(suite: Suite, runs: Sequence[PresetRun], benchmark: str) -> tuple[str, str]:
    """The peers suite: its Table 1 and Table 2 analogs (``fasteqa.tables.peers``), md and html."""
    from fasteqa.tables import peers

    by_preset = {r.preset: r for r in runs}
    labelled = [(row.label, row.preset, _load(by_preset[row.preset])) for row in suite.rows]
    t1, t2 = peers.peer_tables(labelled)
    infos = [info for _, _, info in labelled if info is not None]
    notes = [n for n in [oracle_note(infos)] if n]
    notes.append(f"Benchmark: {benchmark}; std over the trials of each run (population std).")
    notes.append(peers.NOTES)
    titles = (f"{suite.title}: Table 1 analog", f"{suite.title}: Table 2 analog (per step)")
    md = [f"## {titles[0]}", "", markdown(peers.TABLE1_HEADER, t1), f"## {titles[1]}", "",
          markdown(peers.TABLE2_HEADER, t2), *[f"{n}\n" for n in notes]]  # fmt: skip
    scores = [(label, None if info is None else info.score) for label, _, info in labelled]
    html = pages.suite_section(titles[0], suite.name, peers.TABLE1_HEADER, t1, scores, [], notes,
                               bool(oracle_note(infos)))  # fmt: skip
    calls = [(r[0], float(r[1]) if r[1].replace(".", "", 1).isdigit() else None) for r in t2]  # calls / step
    html += pages.suite_section(titles[1], f"{suite.name}-cost", peers.TABLE2_HEADER, t2, calls, [],
                                notes[-1:], False)  # fmt: skip
    return "\n".join(md), html
