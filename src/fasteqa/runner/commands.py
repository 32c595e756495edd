"""The handlers of the ``fasteqa`` subcommands (the argument parser is ``fasteqa.cli``).

Each ``cmd_<name>(args)`` returns an exit code and raises ``FastEQAError`` for bad input; heavy
modules are imported inside the handler that needs them so that ``fasteqa --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from fasteqa.errors import ConfigError
from fasteqa.runner.options import progress_for, resolve_config, timestamp


def _out(text: str = "") -> None:
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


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
        **kw,
    )


def _print_summary(summary: dict[str, Any], out_dir: Path) -> None:
    def pct(key: str) -> str:
        v = summary.get(key)
        return "-" if v is None else f"{v:.1f}"

    _out(
        f"episodes {summary.get('n_episodes')}  errors {summary.get('n_errors')}  "
        f"success rate {pct('success_rate')}  LLM-Match {pct('llm_match')}  LLM score {pct('llm_score')}  "
        f"E_path {pct('e_path')}"
    )
    t = summary.get("mean_step_time_s")
    if t is not None:
        _out(f"mean step time {t:.3f} s")
    _out(f"report: {out_dir / 'report.html'}")


def _simulator_line(sim: Any) -> str:
    return f"simulator {sim.kind}" + (f" (HM3D folder {sim.hm3d_root})" if sim.hm3d_root else "")


def cmd_eval(args: argparse.Namespace) -> int:
    from fasteqa.bench import load_benchmark, parse_spec
    from fasteqa.evaluate import plan_evaluation, run_evaluation
    from fasteqa.runner.simulators import resolve_simulator

    config = resolve_config(args)
    options = _eval_options(args)
    kind, _ = parse_spec(args.benchmark)
    sim = resolve_simulator(kind, args.sim, args.hm3d_root, what=args.benchmark)
    questions = load_benchmark(args.benchmark)
    out = Path(args.out)
    if args.dry_run:
        plan = plan_evaluation(args.benchmark, out, config, options, questions=questions, simulator=sim)
        _out(_dump_config(config))
        _out(_simulator_line(sim))
        _out(
            f"benchmark {args.benchmark}: {len(questions)} questions, {plan.n_questions} selected, "
            f"{plan.n_episodes} episodes ({plan.n_done} already in {out}, "
            f"{plan.n_episodes - plan.n_done} to run)"
        )
        if plan.conflict:
            _out(f"{out} holds a run with another configuration ({plan.conflict}): needs --force")
        return 0
    outcome = run_evaluation(
        args.benchmark,
        out,
        config,
        options,
        progress=progress_for(args, 0, "eval"),
        questions=questions,
        simulator=sim,
    )
    _print_summary(outcome.summary, out)
    return 0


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


def cmd_run(args: argparse.Namespace) -> int:
    from fasteqa.evaluate import EvalOptions, run_evaluation
    from fasteqa.runner.simulators import resolve_simulator
    from fasteqa.types import Question

    config = resolve_config(args)
    scene = args.scene.strip()
    # habitat:SCENE, or a bare HM3D scene id with --sim habitat; everything else is procedural.
    habitat_scene = scene.startswith("habitat:") or (args.sim == "habitat" and ":" not in scene)
    sim = resolve_simulator(
        "habitat" if habitat_scene else "procedural", args.sim, args.hm3d_root, what=f"scene {scene}"
    )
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
    question = Question(
        question_id="question",
        scene_id=sim.scene_spec(scene),
        question=args.question,
        choices=choices,
        answer=answer,
        init_pose=_parse_start(args.start),
        benchmark="procedural",
    )
    out = Path(args.out or f"runs/run-{timestamp()}")
    if args.dry_run:
        from fasteqa.runner.simulators import check_scenes

        check_scenes(sim, [question])
        _out(_dump_config(config))
        _out(_simulator_line(sim))
        _out(f"would answer {args.question!r} in {question.scene_id} into {out}")
        return 0
    spec = json.dumps(
        {"scene": question.scene_id, "question": args.question, "choices": choices, "start": args.start}
    )
    outcome = run_evaluation(
        f"question:{spec}",
        out,
        config,
        EvalOptions(),
        questions=[question],
        progress=progress_for(args, 1, "run"),
        simulator=sim,
    )
    row = outcome.rows[0]
    if row.get("error"):
        raise ConfigError(f"the episode failed: {row['error']}")
    _out(f"question: {args.question}")
    if choices:
        for i, c in enumerate(choices):
            _out(f"  {chr(65 + i)}. {c}")
    verdict = {True: "  (correct)", False: "  (wrong)"}.get(row.get("correct"), "")
    _out(f"answer: {row['prediction']}{verdict}")
    if row.get("reasoning"):
        _out(f"reasoning: {row['reasoning']}")
    _out(
        f"steps {row['steps']}/{row['max_steps']}, path {row['path_length_m']:.1f} m, "
        f"stop: {row['stop_reason']}"
    )
    _out(f"report: {out / row['episode_dir'] / 'episode.html'}" if row.get("episode_dir") else f"run: {out}")
    return 0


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
    from fasteqa.bench.generator import generate_benchmark, write_jsonl
    from fasteqa.config import get_preset
    from fasteqa.evaluate import EvalOptions, run_evaluation

    if args.questions < 1:
        raise ConfigError(f"--questions must be >= 1, got {args.questions}")
    config = get_preset("fast-eqa").with_overrides({"seed": 0})
    out = Path(args.out)
    if args.dry_run:
        _out(_dump_config(config))
        _out(
            f"would generate {args.questions} questions in house procedural:{args.seed} "
            f"and run them into {out}"
        )
        return 0
    prog = progress_for(args, 0, "demo")
    prog.message(f"generating questions for house procedural:{args.seed} ...")
    # The generator balances categories over the whole benchmark, so the questions of one house are
    # drawn from a small benchmark of four houses and only this house's are kept.
    scene = f"procedural:{args.seed}"
    generated = generate_benchmark(
        range(args.seed, args.seed + 4), per_house=max(20, 3 * args.questions), rng_seed=args.seed
    )
    rows = demo_questions([r for r in generated if r["scene_id"] == scene], args.questions)
    bench = write_jsonl(rows, out / "benchmark.jsonl")
    outcome = run_evaluation(str(bench), out, config, EvalOptions(), progress=prog)
    for row in outcome.rows:
        _out(f"[{row['category']}] {row['question']}")
        if row.get("choices"):
            _out("    " + "  ".join(f"{chr(65 + i)}. {c}" for i, c in enumerate(row["choices"])))
        verdict = {True: "correct", False: "wrong"}.get(row.get("correct"))
        if verdict is None:
            verdict = f"judge score {row.get('llm_score')}/5"
        _out(
            f"    answer {row.get('prediction')!r} (truth {row.get('answer')!r}): {verdict}"
            + (f"  error: {row['error']}" if row.get("error") else "")
        )
    _print_summary(outcome.summary, out)
    return 0


# ----------------------------------------------------------------------------- report / parse


def cmd_report(args: argparse.Namespace) -> int:
    from fasteqa.evaluate import finalize
    from fasteqa.runner import rundir

    out = Path(args.dir)
    if not (out / rundir.RESULTS_JSONL).exists():
        raise ConfigError(f"{out} is not a run directory (no {rundir.RESULTS_JSONL})")
    if args.episodes:
        from fasteqa.report.episode import draw_episode

        folders = [p for p in sorted((out / rundir.EPISODES_DIR).glob("*")) if (p / "episode.json").exists()]
        prog = progress_for(args, len(folders), "report", unit="episodes", show_success=False)
        for folder in folders:
            draw_episode(folder)
            prog.advance(folder.name)
        prog.close()
    _, summary = finalize(out)
    _print_summary(summary, out)
    return 0


def cmd_parse(args: argparse.Namespace) -> int:
    from fasteqa.agent.question import parse_question
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.factory import build_perception
    from fasteqa.runner.options import parse_overrides
    from fasteqa.types import Question

    if bool(args.text) == bool(args.benchmark):
        raise ConfigError("give either a question TEXT or --benchmark SPEC")
    if args.benchmark:
        from fasteqa.bench import load_benchmark

        questions = load_benchmark(args.benchmark)
    else:
        questions = [Question("question", "", args.text)]
    config = FastEQAConfig().with_overrides(
        {"perception.parser": args.parser, **parse_overrides(args.overrides)}
    )
    parser = build_perception(config.perception).parser
    for q in questions:
        parsed = parse_question(parser, q)
        if args.json:
            _out(
                json.dumps(
                    {
                        "question_id": q.question_id,
                        "question": q.question,
                        "question_type": parsed.question_type,
                        "targets": [{"name": t.name, "room": t.room, "text": t.text} for t in parsed.targets],
                        "rooms": list(parsed.rooms),
                        "source": parsed.source,
                    }
                )
            )
        else:
            _out(q.question if not args.benchmark else f"{q.question_id}: {q.question}")
            _out(f"  type: {parsed.question_type}   parser: {parsed.source}")
            _out(f"  targets: {', '.join(t.text for t in parsed.targets) or '-'}")
            _out(f"  rooms: {', '.join(parsed.rooms) or '-'}")
    return 0


# ----------------------------------------------------------------------------- bench


def cmd_bench(args: argparse.Namespace) -> int:
    return {"generate": _bench_generate, "info": _bench_info, "mapping": _bench_mapping}[args.bench_command](
        args
    )


def _bench_generate(args: argparse.Namespace) -> int:
    from fasteqa.bench.generator import generate_benchmark, write_jsonl

    if args.houses < 1:
        raise ConfigError(f"--houses must be >= 1, got {args.houses}")
    seeds = list(range(args.seed, args.seed + args.houses))
    if args.dry_run:
        _out(
            f"would generate up to {args.per_house} questions in each of houses {seeds[0]}..{seeds[-1]} "
            f"into {args.out}"
        )
        return 0
    prog = progress_for(args, len(seeds), "bench generate", unit="houses", show_success=False)
    rows = generate_benchmark(
        seeds,
        per_house=args.per_house,
        rng_seed=args.seed,
        progress=lambda done, total: prog.advance(f"house {seeds[done - 1]}"),
    )
    prog.close()
    path = write_jsonl(rows, args.out)
    cats = Counter(r["category"] for r in rows)
    _out(f"{len(rows)} questions from {len(seeds)} houses -> {path}")
    _out("categories: " + ", ".join(f"{c} {n}" for c, n in cats.most_common()))
    return 0


def _bench_info(args: argparse.Namespace) -> int:
    from fasteqa.bench.info import benchmark_info, format_info

    info = benchmark_info(args.spec)
    _out(json.dumps(info, indent=2) if args.json else format_info(info))
    return 0


def _bench_mapping(args: argparse.Namespace) -> int:
    from fasteqa.mapping.timing import run_mapping_benchmark

    if not args.voxel > 0:
        raise ConfigError(f"--voxel must be > 0, got {args.voxel}")
    prog = progress_for(args, 1, "bench mapping", unit="runs", show_success=False)
    prog.message(f"mapping {args.frames} at {args.voxel} m ...")
    result = run_mapping_benchmark(args.frames, args.voxel, args.out)
    prog.close()
    if isinstance(result, dict):
        keys = [k for k in ("frames", "integrate_ms_median", "plan_ms_median") if k in result]
        _out(
            "  ".join(f"{k} {result[k] if not isinstance(result[k], list) else len(result[k])}" for k in keys)
        )
    _out(f"wrote {args.out}")
    return 0
