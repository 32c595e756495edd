"""The handler of ``fasteqa judge``: score a run's open answers again (``fasteqa.tables.rejudge``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from fasteqa import rundir
from fasteqa.cli.options import echo, parse_overrides, progress_for, summary_line
from fasteqa.errors import ConfigError


def cmd_judge(args: argparse.Namespace) -> int:
    from fasteqa.tables.rejudge import rejudge_run

    out = Path(args.dir)
    if not (out / rundir.RESULTS_JSONL).is_file():
        raise ConfigError(f"{out} is not a run directory (no {rundir.RESULTS_JSONL})")
    overrides = parse_overrides(args.overrides)
    if any(not k.startswith("perception.") for k in overrides):
        bad = next(k for k in overrides if not k.startswith("perception."))
        raise ConfigError(f"fasteqa judge takes only perception.* overrides, got --set {bad}")
    from fasteqa.bench.judge import is_open

    n_open = sum(1 for r in rundir.read_results(out / rundir.RESULTS_JSONL) if is_open(r))
    prog = progress_for(args, n_open, "judge", unit="answers", show_success=False)
    writer = None
    if not args.no_report:
        from fasteqa.report.run import write_run_report as writer
    try:
        outcome = rejudge_run(
            out, args.judge, args.prompt, overrides, on_row=prog.advance, write_report=writer
        )
    finally:
        prog.close()
    if not outcome.n_open:
        echo(f"{out} holds no open answers: nothing to judge (multiple-choice questions need no judge)")
        return 0
    j, c = outcome.judge, outcome.counts
    sha = str(j["prompt_sha256"] or "-")[:12]
    prompt = f", prompt {j['prompt']} (sha256 {sha})" if j["prompt"] else ""
    echo(
        f"scored {outcome.n_open} open answers with the {j['kind']} judge {j['backend']}{prompt}: "
        f"{c['judged']} judged, {c['cached']} from the cache, {c['unanswered']} unanswered (σ = 1), "
        f"{c['failed']} failed (σ = 1)"
    )
    echo(summary_line(outcome.summary))
    echo(f"rewrote {out / rundir.RESULTS_JSONL} and {out / rundir.SUMMARY_JSON}")
    return 0
