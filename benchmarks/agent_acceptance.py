"""Agent acceptance on unseen procedural houses: FAST-EQA vs FBE vs blind (semantic backend).

Generates a benchmark from houses the tests never use (seeds 1000, 1001, ... by default), runs
each policy through the resumable runner, and prints per policy: multiple-choice success rate,
chance, success on multi-target comparison questions, how often and how early (steps) the first
evidence view was seen, with the spread over houses.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/agent_acceptance.py --houses 10 --workers 2

Targets: fast-eqa SR >= 90 % and at least 8 points above fbe, blind within 10 points of chance,
fast-eqa's mean first evidence step below fbe's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from fasteqa.agent.registry import get_preset  # noqa: E402
from fasteqa.bench.procedural.generator import generate_benchmark, write_jsonl  # noqa: E402
from fasteqa.evaluate import EvalOptions, run_evaluation  # noqa: E402

PLACEHOLDER = "(do not choose this option)"


def chance(row: dict) -> float:
    """1 / number of real options of a multiple-choice row."""
    real = [c for c in row["choices"] if c.strip().lower() != PLACEHOLDER]
    return 1.0 / max(1, len(real))


def mean_std(values: list[float]) -> str:
    if not values:
        return "-"
    sd = statistics.pstdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.2f} ± {sd:.2f}"


def report(policy: str, rows: list[dict]) -> None:
    mc = [r for r in rows if r["choices"]]
    sr = 100.0 * sum(bool(r["correct"]) for r in mc) / max(1, len(mc))
    ch = 100.0 * sum(chance(r) for r in mc) / max(1, len(mc))
    comp = [r for r in mc if r["category"] == "comparison"]
    comp_sr = 100.0 * sum(bool(r["correct"]) for r in comp) / max(1, len(comp))
    with_evidence = [r for r in rows if r.get("evidence_ids", r.get("evidence"))] or rows
    seen = [r for r in with_evidence if r["first_evidence_step"] is not None]
    per_house: dict[str, list[int]] = defaultdict(list)
    for r in seen:
        per_house[r["scene_id"]].append(r["first_evidence_step"])
    house_means = [statistics.mean(v) for v in per_house.values()]
    sr_house = defaultdict(list)
    for r in mc:
        sr_house[r["scene_id"]].append(100.0 * bool(r["correct"]))
    per_house_sr = mean_std([statistics.mean(v) for v in sr_house.values()])
    print(
        f"{policy:<10} SR {sr:5.1f} (chance {ch:4.1f}; per house {per_house_sr})"
        f"  comparison SR {comp_sr:5.1f} (n={len(comp)})  evidence seen {len(seen)}/{len(with_evidence)}"
        f"  first-evidence step {mean_std([float(s['first_evidence_step']) for s in seen])}"
        f" (per-house means {mean_std(house_means)})  errors {sum(bool(r['error']) for r in rows)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--houses", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1000, help="first house seed")
    ap.add_argument("--per-house", type=int, default=6)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--policies", default="fast-eqa,fbe,blind")
    ap.add_argument("--out", default=None, help="keep the run directories here (default: a temp dir)")
    args = ap.parse_args()

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="fasteqa-accept-"))
    bench = out / "bench.jsonl"
    write_jsonl(
        generate_benchmark(range(args.seed, args.seed + args.houses), args.per_house, rng_seed=0), bench
    )
    print(f"{args.houses} houses from seed {args.seed}, benchmark {bench}")
    for policy in args.policies.split(","):
        outcome = run_evaluation(
            str(bench),
            out / policy,
            get_preset(policy),
            EvalOptions(workers=args.workers, record=False, report=False, force=True),
        )
        rows = [
            json.loads(line) for line in (out / policy / "results.jsonl").read_text().splitlines() if line
        ]
        report(policy, rows)
        print(f"{'':<10} {outcome.wall_time_s:.0f} s wall")


if __name__ == "__main__":
    main()
