"""The commands that put runs together: merge, compare, ablate, export (``fasteqa.tables``).

``add_table_commands`` adds their parsers (``fasteqa.cli.parser`` passes its helpers in, so this
module does not import the parser); ``cmd_<name>(args)`` are their handlers.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fasteqa.cli.options import echo, oracle_label, progress_for, resolve_config

EXAMPLES = {
    "merge": """examples:
  fasteqa eval --benchmark bench.jsonl --out runs/s0 --shard 0/2      # on one machine
  fasteqa eval --benchmark bench.jsonl --out runs/s1 --shard 1/2      # on another
  fasteqa merge runs/s0 runs/s1 --out runs/all""",
    "compare": """examples:
  fasteqa compare runs/fast-eqa runs/fbe runs/blind
  fasteqa compare runs/* --format latex --out table.tex
  fasteqa compare runs/fast-eqa runs/fbe --format html --categories --out compare.html
  fasteqa compare runs/a runs/b --labels "ours,baseline" --format csv""",
    "ablate": """examples:
  fasteqa bench generate --houses 50 --seed 1000 --out bench.jsonl
  fasteqa ablate --benchmark bench.jsonl --out runs/table3 --suite table3 --trials 3 --workers 2
  fasteqa ablate --benchmark bench.jsonl --out runs/sweeps --suite all --limit 20
Rerunning the same command skips the finished presets and resumes a half-finished one.""",
    "export": """examples:
  fasteqa export runs/aeqa --format openeqa --out predictions.json
  fasteqa export runs/aeqa --format openeqa --trial 1""",
}


def add_table_commands(
    subs: Any, sub: Callable[..., argparse.ArgumentParser], helpers: dict[str, Callable]
) -> None:
    """Add merge, compare, ablate and export; ``sub`` makes a subparser, ``helpers`` has the
    parser's ``sim_args``, ``common`` and ``spec_list``."""
    from fasteqa.cli.choices import LazyText

    p = sub(subs, "merge", "merge the run directories of the shards of one evaluation")
    p.epilog = EXAMPLES["merge"]
    p.add_argument("shards", nargs="+", metavar="SHARD_DIR", help="run directories of the shards")
    p.add_argument("--out", required=True, metavar="DIR", help="the merged run directory (new)")
    p.add_argument("--force", action="store_true", help="replace the run that --out holds")
    p.add_argument("--no-episodes", action="store_true", help="rows only: do not link the episode folders")
    helpers["common"](p, dry_run=False)

    p = sub(subs, "compare", "one table row per run: score ± std, normalized steps, E_path, step time")
    p.epilog = EXAMPLES["compare"]
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directories")
    p.add_argument(
        "--format", default="md", choices=("md", "csv", "latex", "html"), help="output format (default: md)"
    )
    p.add_argument("--out", metavar="FILE", help="write to FILE (default: stdout)")
    p.add_argument("--categories", action="store_true", help="one column per question category")
    p.add_argument("--labels", metavar="A,B,...", help="names of the runs in order (default: folder names)")
    p.add_argument("--title", help="caption (LaTeX) or heading (HTML)")

    p = sub(subs, "ablate", "run every preset of an ablation suite and write its table in the paper's layout")
    p.epilog = EXAMPLES["ablate"]
    p.add_argument("--benchmark", required=True, metavar="SPEC", help=LazyText(helpers["spec_list"]))
    p.add_argument(
        "--out", required=True, metavar="DIR", help="folder of the suite: DIR/<preset>/, DIR/table.md"
    )
    p.add_argument("--suite", default="table3", help=LazyText(_suite_help))
    p.add_argument("--trials", type=int, default=3, help="trials per question (default: 3, as the paper)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default: 1)")
    p.add_argument("--limit", type=int, help="only the first N questions")
    p.add_argument("--no-record", action="store_true", help="do not record episodes")
    p.add_argument("--max-model-errors", type=int, default=3, metavar="N", help="circuit breaker (see eval)")
    p.add_argument("--no-preflight", action="store_true", help="skip the model endpoint check")
    g = p.add_argument_group("configuration applied to every preset (then --set)")
    g.add_argument("--config", metavar="FILE.json", help="config overrides as nested JSON")
    g.add_argument("--perception", metavar="BACKEND", help="serve every role this backend can serve with it")
    g.add_argument("--seed", type=int, help="agent seed")
    g.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one value"
    )
    helpers["sim_args"](p, "procedural for FILE.jsonl, habitat for the HM3D benchmarks")
    helpers["common"](p)

    p = sub(subs, "export", "write a run's answers for another tool's evaluation")
    p.epilog = EXAMPLES["export"]
    p.add_argument("dir", metavar="RUN_DIR", help="run directory")
    p.add_argument("--format", required=True, choices=("openeqa",), help="openeqa: [{question_id, answer}]")
    p.add_argument("--out", metavar="FILE", help="write to FILE (default: stdout)")
    p.add_argument("--trial", type=int, default=0, help="which trial's answers (default: 0)")


def _suite_help() -> str:
    from fasteqa.tables.suites import suite_names

    return f"suite: {', '.join(suite_names())} (default: table3)"


def _write(text: str, out: str | None, what: str) -> None:
    if out is None:
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    sys.stderr.write(f"{what} -> {path}\n")


def cmd_merge(args: argparse.Namespace) -> int:
    from fasteqa.report.run import write_run_report
    from fasteqa.tables.merge import merge_runs

    outcome = merge_runs(
        args.shards, args.out, force=args.force, episodes=not args.no_episodes, write_report=write_run_report
    )
    parts = ", ".join(f"{n} from {s}" for s, n in outcome.rows_per_shard.items())
    dropped = f"{outcome.n_duplicates} duplicates dropped"
    echo(f"merged {outcome.n_rows} rows ({parts}; {dropped}) into {outcome.out_dir}")
    for w in outcome.warnings:
        echo(f"warning: {w}")
    s = outcome.summary
    sr = s.get("success_rate")
    echo(
        f"episodes {s.get('n_episodes')}  errors {s.get('n_errors')}  success rate "
        f"{'-' if sr is None else f'{sr:.1f}'}  {oracle_label(s.get('oracle_roles'))}"
    )
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from fasteqa.errors import ConfigError
    from fasteqa.tables.compare import render
    from fasteqa.tables.runs import load_run

    labels = [t.strip() for t in args.labels.split(",")] if args.labels else [None] * len(args.runs)
    if len(labels) != len(args.runs):
        raise ConfigError(
            f"--labels names {len(labels)} runs, but {len(args.runs)} run directories are given"
        )
    runs = [load_run(d, label) for d, label in zip(args.runs, labels, strict=True)]
    _write(render(runs, args.format, categories=args.categories, title=args.title or ""), args.out, "table")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from fasteqa.rundir import load_rows
    from fasteqa.tables.export import export_rows
    from fasteqa.tables.runs import check_run_dir

    check_run_dir(Path(args.dir))
    text, n = export_rows(load_rows(args.dir), args.format, trial=args.trial)
    _write(text, args.out, f"{n} answers")
    return 0


def cmd_ablate(args: argparse.Namespace) -> int:
    from fasteqa import report
    from fasteqa.bench import load_benchmark, parse_spec
    from fasteqa.evaluate import EvalOptions
    from fasteqa.runner.simulators import resolve_simulator
    from fasteqa.tables.ablate import run_ablation
    from fasteqa.tables.suites import get_suites, suite_presets

    presets = suite_presets(get_suites(args.suite))
    configs = {p: resolve_config(argparse.Namespace(**{**vars(args), "preset": p})) for p in presets}
    options = EvalOptions(
        limit=args.limit,
        trials=args.trials,
        workers=args.workers,
        record=not args.no_record,
        max_model_errors=args.max_model_errors,
        preflight=not args.no_preflight,
        episode_report=report.EPISODE_REPORT,
        run_report=report.RUN_REPORT,
    )
    kind, _ = parse_spec(args.benchmark)
    sim = resolve_simulator(kind, args.sim, args.hm3d_root, what=args.benchmark)
    questions = load_benchmark(args.benchmark)
    if args.dry_run:
        echo(f"suite {args.suite}: presets {', '.join(presets)} into {args.out}/<preset>/")
        return 0

    def say(text: str) -> None:
        if not args.quiet:
            sys.stderr.write(f"ablate {text}\n")
            sys.stderr.flush()

    outcome = run_ablation(
        args.benchmark,
        args.out,
        args.suite,
        configs,
        options,
        say=say,
        progress=lambda p: progress_for(args, 0, p),
        questions=questions,
        simulator=sim,
    )
    echo(outcome.tables[0].read_text(encoding="utf-8"))
    echo(f"tables: {outcome.tables[0]}, {outcome.tables[1]}")
    return 0
