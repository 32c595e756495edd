"""The handlers of the ``fasteqa`` commands that write a run directory: eval, run, demo, report
(the argument parser is ``fasteqa.cli.parser``; parse and bench are in ``fasteqa.cli.tools``).

Each ``cmd_<name>(args)`` returns an exit code and raises ``FastEQAError`` for bad input; heavy
modules are imported inside the handler that needs them so that ``fasteqa --help`` stays fast.
The runner draws no report by itself: these handlers pass ``fasteqa.report``'s drawers
(``REPORTS``), and eval, run and demo log to the run directory's run.log.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
import os
from pathlib import Path
from typing import Any

from fasteqa import report, rundir
from fasteqa.cli.logs import run_log
from fasteqa.cli.options import echo, progress_for, resolve_config, score_text, summary_line, timestamp
from fasteqa.errors import ConfigError
from fasteqa.types import choice_letter, format_choices

log = logging.getLogger(__name__)

# The drawers of the episode reports and report.html (``EvalOptions``'s report hooks).
REPORTS = {"episode_report": report.EPISODE_REPORT, "run_report": report.RUN_REPORT}


def _dump_config(config: Any) -> str:
    return json.dumps(config.to_dict(), indent=2, default=str)


# ----------------------------------------------------------------------------- eval / run / demo


def _eval_options(args: argparse.Namespace, **kw: Any):
    from fasteqa.evaluate import EvalOptions, parse_shard

    return EvalOptions(
        limit=getattr(args, "limit", None),
        trials=getattr(args, "trials", 1),
        shard=parse_shard(getattr(args, "shard", "0/1")),
        workers=getattr(args, "workers", 1),
        executor=getattr(args, "executor", "local"),
        ray_address=getattr(args, "ray_address", None),
        resume=getattr(args, "resume", False),
        force=getattr(args, "force", False),
        record=not getattr(args, "no_record", False),
        keep_errors=getattr(args, "keep_errors", False),
        max_model_errors=getattr(args, "max_model_errors", 3),
        preflight=not getattr(args, "no_preflight", False),
        **REPORTS,
        **kw,
    )


def _print_summary(summary: dict[str, Any], out_dir: Path) -> None:
    echo(summary_line(summary))
    t, per_step = summary.get("step_time_s"), summary.get("mean_step_time_s")
    if t is not None:  # the paper's (Table 2): loop iterations, the spin in, parse and answer out
        extra = "" if per_step is None else f" (all stages per counted step: {per_step:.3f} s)"
        echo(f"step time {t:.3f} s per loop iteration{extra}")
    elif per_step is not None:
        echo(f"mean step time {per_step:.3f} s")
    echo(f"report: {out_dir / rundir.REPORT_HTML}")
    log.info("summary: %s", json.dumps(summary, default=str))
    warning = fallback_warning(summary.get("fallbacks"), out_dir)
    if warning:
        echo(warning)
    n_errors = int(summary.get("n_errors") or 0)
    if n_errors:
        echo(
            f"{n_errors} of {summary.get('n_episodes')} episodes ended in error (rows in "
            f"{out_dir / rundir.RESULTS_JSONL}); rerun (without --keep-errors) to run them again"
        )


def _exit_code(summary: dict[str, Any]) -> int:
    """0 when every episode is done, 1 when any ended in error."""
    return 1 if int(summary.get("n_errors") or 0) else 0


def _evaluate(out: Path, **kw: Any):
    """``run_evaluation`` that turns the circuit breaker into one line (its summary is written)."""
    from fasteqa.evaluate import run_evaluation
    from fasteqa.runner.checks import CircuitOpen

    try:
        return run_evaluation(out_dir=out, **kw), None
    except CircuitOpen as e:
        log.info("%s", e)
        return None, e


def fallback_warning(fallbacks: Any, out_dir: Path) -> str | None:
    """One warning line when any model fallback happened (None when none did)."""
    if not fallbacks:
        return None
    total = sum(int(n) for n in fallbacks.values())
    kinds = ", ".join(f"{k} {n}" for k, n in fallbacks.items())
    return (
        f"warning: {total} model fallbacks ({kinds}); see 'fallbacks' in "
        f"{out_dir / rundir.SUMMARY_JSON} and in the rows of {out_dir / rundir.RESULTS_JSONL}"
    )


def _command_line(args: argparse.Namespace) -> str:
    """The command as run.log records it."""
    return " ".join(["fasteqa", *getattr(args, "argv", [])])


def _simulator_line(sim: Any) -> str:
    return f"simulator {sim.kind}" + (f" (HM3D folder {sim.hm3d_root})" if sim.hm3d_root else "")


def cmd_eval(args: argparse.Namespace) -> int:
    from fasteqa.bench import load_benchmark, parse_spec
    from fasteqa.evaluate import plan_evaluation
    from fasteqa.runner.simulators import resolve_simulator

    config = resolve_config(args)
    options = _eval_options(args)
    kind, _ = parse_spec(args.benchmark)
    sim = resolve_simulator(kind, args.sim, args.hm3d_root, what=args.benchmark)
    questions = load_benchmark(args.benchmark)
    out = Path(args.out)
    if args.dry_run:
        plan = plan_evaluation(args.benchmark, out, config, options, questions=questions, simulator=sim)
        echo(_dump_config(config))
        echo(_simulator_line(sim))
        echo(
            f"benchmark {args.benchmark}: {len(questions)} questions, {plan.n_questions} selected, "
            f"{plan.n_episodes} episodes ({plan.n_done} already in {out}, "
            f"{plan.n_episodes - plan.n_done} to run)"
        )
        if plan.conflict:
            echo(f"{out} holds a run with another configuration ({plan.conflict}): needs --force")
        return 0
    with run_log(out, _command_line(args)):
        outcome, stopped = _evaluate(
            out,
            benchmark=args.benchmark,
            config=config,
            options=options,
            progress=progress_for(args, 0, "eval"),
            questions=questions,
            simulator=sim,
        )
        if stopped is not None:
            return _stopped(stopped, out)
        _print_summary(outcome.summary, out)
    return _exit_code(outcome.summary)


def _stopped(e: Exception, out: Path) -> int:
    import sys

    sys.stderr.write(f"fasteqa: error: {' '.join(str(e).split())}\n")
    try:
        summary = json.loads((out / rundir.SUMMARY_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return 1
    _print_summary(summary, out)
    return 1


def _parse_start(text: str | None):
    from fasteqa.types import Pose

    if not text:
        return None
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError as e:
        raise ConfigError(f"--start must be X,Y[,YAW] numbers, got {text!r}") from e
    if len(parts) not in (2, 3) or not all(math.isfinite(v) for v in parts):
        raise ConfigError(f"--start must be X,Y[,YAW] numbers, got {text!r}")
    return Pose(parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)


def _question(args: argparse.Namespace, sim: Any):
    """The Question of ``fasteqa run``: --scene, --question, --choices, --answer, --start."""
    from fasteqa.types import Question

    choices = tuple(c.strip() for c in args.choices.split("|")) if args.choices else None
    if choices is not None and (len(choices) < 2 or not all(choices)):
        raise ConfigError(
            f"--choices needs at least two non-empty options separated by '|', got {args.choices!r}"
        )
    answer = args.answer
    if choices and answer is not None:
        letter = answer.strip().upper()
        if len(letter) != 1 or not 0 <= ord(letter) - 65 < len(choices):
            raise ConfigError(
                f"--answer must be one of the letters A..{chr(64 + len(choices))}, got {answer!r}"
            )
        answer = letter
    return Question(
        question_id="question",
        scene_id=sim.scene_spec(args.scene.strip()),
        question=args.question,
        choices=choices,
        answer=answer,
        init_pose=_parse_start(args.start),
        benchmark="procedural",
    )


def cmd_run(args: argparse.Namespace) -> int:
    from fasteqa.evaluate import EvalOptions, run_evaluation
    from fasteqa.runner.simulators import resolve_simulator

    config = resolve_config(args)
    scene = args.scene.strip()
    # habitat:SCENE, or a bare HM3D scene id with --sim habitat; everything else is procedural.
    habitat_scene = scene.startswith("habitat:") or (args.sim == "habitat" and ":" not in scene)
    sim = resolve_simulator(
        "habitat" if habitat_scene else "procedural", args.sim, args.hm3d_root, what=f"scene {scene}"
    )
    if not args.question.strip():
        raise ConfigError("--question must not be empty")
    question = _question(args, sim)
    # The pid keeps two runs started in the same second apart.
    out = Path(args.out or f"runs/run-{timestamp()}-{os.getpid()}")
    if args.dry_run:
        from fasteqa.runner.simulators import check_scenes

        check_scenes(sim, [question])
        echo(_dump_config(config))
        echo(_simulator_line(sim))
        echo(f"would answer {args.question!r} in {question.scene_id} into {out}")
        return 0
    spec = json.dumps(
        {
            "scene": question.scene_id,
            "question": args.question,
            "choices": question.choices,
            "start": args.start,
        }
    )
    with run_log(out, _command_line(args)):
        outcome = run_evaluation(
            f"question:{spec}",
            out,
            config,
            EvalOptions(**REPORTS),
            questions=[question],
            progress=progress_for(args, 1, "run"),
            simulator=sim,
        )
        row = outcome.rows[0]
        if row.get("error"):
            import sys

            sys.stderr.write(f"fasteqa: error: the episode failed: {' '.join(row['error'].split())}\n")
            return 1
        _print_answer(question, row, out)
    return 0


def _print_answer(question: Any, row: dict[str, Any], out: Path) -> None:
    echo(f"question: {question.question}")
    if question.choices:
        for i, c in enumerate(question.choices):
            echo(f"  {choice_letter(i)}. {c}")
    verdict = {True: "  (correct)", False: "  (wrong)"}.get(row.get("correct"), "")
    if not question.choices and row.get("llm_score") is not None:
        verdict = f"  ({score_text(row)})"
    echo(f"answer: {row['prediction']}{verdict}")
    log.info("answer: %s%s, steps %s, stop: %s", row["prediction"], verdict, row["steps"], row["stop_reason"])
    if row.get("reasoning"):
        echo(f"reasoning: {row['reasoning']}")
    echo(
        f"steps {row['steps']}/{row['max_steps']}, path {row['path_length_m']:.1f} m, "
        f"stop: {row['stop_reason']}"
    )
    report_path = out / str(row.get("episode_dir")) / rundir.EPISODE_HTML
    echo(f"report: {report_path}" if row.get("episode_dir") else f"run: {out}")


def demo_questions(rows: list[dict[str, Any]], n: int) -> list[dict[str, Any]]:
    """Up to ``n`` generated rows: one open question (when there is one) and one multiple-choice
    question per category, then the rest in order."""
    open_rows = [r for r in rows if r.get("choices") is None]
    picked: list[dict[str, Any]] = open_rows[:1] if n > 1 else []
    seen: set[str] = set()
    for row in rows:
        if row.get("choices") is not None and row["category"] not in seen and len(picked) < n:
            seen.add(row["category"])
            picked.append(row)
    picked += [r for r in rows if r not in picked]
    return picked[:n]


def cmd_demo(args: argparse.Namespace) -> int:
    from fasteqa.agent.registry import get_preset
    from fasteqa.bench.procedural.generator import generate_benchmark, write_jsonl
    from fasteqa.evaluate import EvalOptions

    if args.questions < 1:
        raise ConfigError(f"--questions must be >= 1, got {args.questions}")
    from fasteqa.cli.options import perception_overrides

    # The demo runs with no oracle role by default: the learned network reads the pixels.
    config = get_preset("fast-eqa").with_overrides({"seed": 0, **perception_overrides(args.perception)})
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a run directory")
    if args.dry_run:
        echo(_dump_config(config))
        echo(
            f"would generate {args.questions} questions in house procedural:{args.seed} "
            f"and run them into {out}"
        )
        return 0
    with run_log(out, _command_line(args)):
        prog = progress_for(args, 0, "demo")
        prog.message(f"generating questions for house procedural:{args.seed} ...")
        # The generator balances categories over the whole benchmark, so the questions of one house
        # are drawn from a small benchmark of four houses and only this house's are kept.
        scene = f"procedural:{args.seed}"
        generated = generate_benchmark(
            range(args.seed, args.seed + 4), per_house=max(20, 3 * args.questions), rng_seed=args.seed
        )
        rows = demo_questions([r for r in generated if r["scene_id"] == scene], args.questions)
        # Another seed into the same folder is another benchmark: refused before anything is
        # overwritten (the saved benchmark's hash is in config.json).
        data = "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in rows).encode("utf-8")
        saved = rundir.read_config(out) or {}
        if saved.get("benchmark_sha256") not in (None, hashlib.sha256(data).hexdigest()):
            raise ConfigError(
                f"{out} holds a demo of another house or question set; choose another --out or "
                "remove the folder"
            )
        bench = write_jsonl(rows, out / "benchmark.jsonl")
        outcome, stopped = _evaluate(
            out, benchmark=str(bench), config=config, options=EvalOptions(**REPORTS), progress=prog
        )
        if stopped is not None:
            return _stopped(stopped, out)
        _print_demo(outcome)
    return _exit_code(outcome.summary)


def _print_demo(outcome: Any) -> None:
    for row in outcome.rows:
        echo(f"[{row['category']}] {row['question']}")
        if row.get("choices"):
            echo("    " + format_choices(row["choices"]))
        verdict = {True: "correct", False: "wrong"}.get(row.get("correct")) or score_text(row)
        echo(
            f"    answer {row.get('prediction')!r} (truth {row.get('answer')!r}): {verdict}"
            + (f"  error: {row['error']}" if row.get("error") else "")
        )
    _print_summary(outcome.summary, outcome.out_dir)


# ----------------------------------------------------------------------------- report


def cmd_report(args: argparse.Namespace) -> int:
    out = Path(args.dir)
    if not (out / rundir.RESULTS_JSONL).exists():
        raise ConfigError(f"{out} is not a run directory (no {rundir.RESULTS_JSONL})")
    with rundir.RunLock(out):  # not while an eval writes the run
        return _report(args, out)


def _report(args: argparse.Namespace, out: Path) -> int:
    from fasteqa.evaluate import finalize
    from fasteqa.report.run import write_run_report

    if args.episodes:
        from fasteqa.report.episode_page import draw_episode

        folders = [
            p
            for p in sorted((out / rundir.EPISODES_DIR).glob("*/*"))
            if (p / rundir.EPISODE_JSON).exists()
        ]
        prog = progress_for(args, len(folders), "report", unit="episodes", show_success=False)
        for folder in folders:
            draw_episode(folder)
            prog.advance(f"{folder.parent.name}/{folder.name}")
        prog.close()
    _, summary = finalize(out, write_report=write_run_report)
    _print_summary(summary, out)
    return 0
