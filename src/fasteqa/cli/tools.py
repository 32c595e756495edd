"""The handlers of ``fasteqa parse`` and ``fasteqa bench generate | info | mapping``.

Each ``cmd_<name>(args)`` returns an exit code and raises ``FastEQAError`` for bad input.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from fasteqa.cli.options import echo, parse_overrides, progress_for
from fasteqa.errors import ConfigError


def cmd_parse(args: argparse.Namespace) -> int:
    from fasteqa.agent.question import parse_question
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.factory import build_perception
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
            echo(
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
            echo(q.question if not args.benchmark else f"{q.question_id}: {q.question}")
            echo(f"  type: {parsed.question_type}   parser: {parsed.source}")
            echo(f"  targets: {', '.join(t.text for t in parsed.targets) or '-'}")
            echo(f"  rooms: {', '.join(parsed.rooms) or '-'}")
    return 0


# ----------------------------------------------------------------------------- bench


def check_output_file(path: Path) -> None:
    """ConfigError (one line) when ``path`` cannot be written as a file: it is a directory, or one
    of its parents is a file."""
    if path.is_dir():
        raise ConfigError(f"--out {path} is a directory, not a file")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"--out {path}: {parent} is a file, not a directory")
            break


def cmd_bench(args: argparse.Namespace) -> int:
    return {"generate": _bench_generate, "info": _bench_info, "mapping": _bench_mapping}[args.bench_command](
        args
    )


def _bench_generate(args: argparse.Namespace) -> int:
    from fasteqa.bench.procedural.generator import generate_benchmark, house_seeds, write_jsonl
    from fasteqa.sim.procedural.config import GENERATOR_VERSIONS

    if args.houses < 1:
        raise ConfigError(f"--houses must be >= 1, got {args.houses}")
    version = GENERATOR_VERSIONS[-1] if args.generator is None else args.generator
    if version not in GENERATOR_VERSIONS:
        valid = ", ".join(map(str, GENERATOR_VERSIONS))
        raise ConfigError(f"--generator must be one of {valid}, got {version}")
    check_output_file(Path(args.out))
    seeds = house_seeds(args.seed, args.houses, args.min_rooms)
    which = f"houses {seeds[0]}..{seeds[-1]}"
    if args.min_rooms > 1:
        which += f" with >= {args.min_rooms} rooms ({len(seeds)} of {seeds[-1] - seeds[0] + 1})"
    if args.dry_run:
        echo(f"would generate up to {args.per_house} questions in each of {which} (house generator "
             f"{version}) into {args.out}")
        return 0
    prog = progress_for(args, len(seeds), "bench generate", unit="houses", show_success=False)
    rows = generate_benchmark(
        seeds,
        per_house=args.per_house,
        rng_seed=args.seed,
        generator_version=version,
        progress=lambda done, total: prog.advance(f"house {seeds[done - 1]}"),
    )
    prog.close()
    path = write_jsonl(rows, args.out)
    cats = Counter(r["category"] for r in rows)
    echo(f"{len(rows)} questions from {len(seeds)} {which} (house generator {version}) -> {path}")
    echo("categories: " + ", ".join(f"{c} {n}" for c, n in cats.most_common()))
    return 0


def _bench_info(args: argparse.Namespace) -> int:
    from fasteqa.bench.info import benchmark_info, format_info

    info = benchmark_info(args.spec)
    echo(json.dumps(info, indent=2) if args.json else format_info(info))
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
        echo(
            "  ".join(f"{k} {result[k] if not isinstance(result[k], list) else len(result[k])}" for k in keys)
        )
    echo(f"wrote {args.out}")
    return 0
