"""Coverage of the lexical question parser on the real HM-EQA and OpenEQA question files.

Prints, per benchmark, the share of questions with at least one target, with at least one target
that is a known object category (not the room or noun-phrase fallback), with at least one room,
and the question types found.

    python tools/parser_coverage.py --benchmarks DIR [--show-misses N]

DIR holds hm-eqa/questions.csv and open-eqa/open-eqa-v0.json.
"""

from __future__ import annotations

import argparse
import ast
import csv
import json
import sys
from collections import Counter
from pathlib import Path

from fasteqa.perception.lexical.parser import LexicalParser


def _hm_eqa(path: Path) -> list[tuple[str, list[str] | None]]:
    with path.open(newline="") as f:
        return [(r["question"], list(ast.literal_eval(r["choices"]))) for r in csv.DictReader(f)]


def _open_eqa(path: Path) -> list[tuple[str, list[str] | None]]:
    return [(item["question"], None) for item in json.loads(path.read_text())]


def coverage(questions: list[tuple[str, list[str] | None]], parser: LexicalParser, show_misses: int) -> dict:
    n_target = n_object = n_room = 0
    types: Counter = Counter()
    misses = []
    for question, choices in questions:
        parsed = parser.parse(question, choices)
        types[parsed.question_type] += 1
        n_target += bool(parsed.targets)
        known = any(parser.lexicon.canonical_object(t.name) for t in parsed.targets)
        n_object += known
        n_room += bool(parsed.rooms)
        if not known and len(misses) < show_misses:
            misses.append(question)
    n = max(len(questions), 1)
    return {
        "n": len(questions),
        "with_target": n_target / n,
        "with_known_object_target": n_object / n,
        "with_room": n_room / n,
        "types": dict(types.most_common()),
        "misses": misses,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--benchmarks", type=Path, required=True, help="folder with hm-eqa/ and open-eqa/")
    ap.add_argument("--show-misses", type=int, default=0, help="print N questions without a known object")
    args = ap.parse_args(argv)
    sources = {
        "hm-eqa": (args.benchmarks / "hm-eqa" / "questions.csv", _hm_eqa),
        "open-eqa": (args.benchmarks / "open-eqa" / "open-eqa-v0.json", _open_eqa),
    }
    parser = LexicalParser()
    found = False
    for name, (path, load) in sources.items():
        if not path.exists():
            print(f"{name}: {path} not found, skipped", file=sys.stderr)
            continue
        found = True
        c = coverage(load(path), parser, args.show_misses)
        print(
            f"{name}: {c['n']} questions; with a target {c['with_target']:.1%}, "
            f"with a known-object target {c['with_known_object_target']:.1%}, "
            f"with a room {c['with_room']:.1%}"
        )
        print(f"  types: {c['types']}")
        for q in c["misses"]:
            print(f"  miss: {q}")
    return 0 if found else 1


if __name__ == "__main__":
    sys.exit(main())
