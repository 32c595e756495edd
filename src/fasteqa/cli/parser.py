"""The argument parser of ``fasteqa``: every subcommand, its options and its examples.

Choices and help that name a family's members (policies, presets, simulators, perception backends,
benchmark kinds) come from ``fasteqa.cli.choices``, looked up only when needed.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

from fasteqa.cli.choices import (
    LazyText,
    Names,
    benchmark_specs,
    compact_names,
    perception_backends,
    policy_names,
    preset_names,
    simulator_kinds,
)

LOG_LEVELS = ("debug", "info", "warning", "error")

EXAMPLES = {
    "demo": """examples:
  fasteqa demo                       # one procedural house, a few questions, report in runs/demo
  fasteqa demo --seed 3 --out runs/demo3 --questions 3
  fasteqa demo --perception semantic --out runs/demo-oracle   # ground-truth perception (ORACLE)""",
    "run": """examples:
  fasteqa run --scene procedural:7 --question "Where is the sofa?" \
      --choices "kitchen|living room|bedroom|bathroom"
  fasteqa run --scene procedural:7 --question "What colour is the bed?" --preset fbe --out runs/one
  fasteqa run --scene habitat:00800-TEEsavR23oF --hm3d-root data/scene_datasets/hm3d \
      --question "Is there a sofa?" --choices "Yes|No"    # HM3D in habitat-sim""",
    "parse": """examples:
  fasteqa parse "Is the lamp in the master bedroom on?"
  fasteqa parse --benchmark bench.jsonl --json
  fasteqa parse "How many chairs are in the kitchen?" --parser openai --set perception.openai.model=gpt-4o""",
    "bench generate": """examples:
  fasteqa bench generate --houses 50 --seed 0 --out bench.jsonl
  fasteqa bench generate --houses 2 --seed 100 --per-house 5 --out tiny.jsonl
  fasteqa bench generate --houses 30 --seed 13000 --min-rooms 8 --per-house 2 --out big.jsonl
  fasteqa bench generate --houses 50 --seed 0 --generator 1 --out old.jsonl""",
    "bench info": """examples:
  fasteqa bench info bench.jsonl
  fasteqa bench info hm-eqa:questions.csv --json""",
    "bench mapping": """examples:
  fasteqa bench mapping --frames frames.npz --out mapping.json
  fasteqa bench mapping --frames frames.npz --voxel 0.05 --out mapping_5cm.json""",
    "eval": """examples:
  fasteqa eval --benchmark bench.jsonl --out runs/fast-eqa
  fasteqa eval --benchmark bench.jsonl --out runs/fbe --preset fbe --workers 2 --trials 3
  fasteqa eval --benchmark bench.jsonl --out runs/k5 --set agent.memory.k=5 --limit 20
  fasteqa eval --benchmark hm-eqa:questions.csv --out runs/hm --hm3d-root data/scene_datasets/hm3d \
      --perception openai --executor ray        # HM3D scenes: habitat-sim is the default there
  fasteqa eval --benchmark bench.jsonl --out runs/shard0 --shard 0/4   # one of four machines
Rerunning the same command resumes: finished episodes are skipped.""",
    "judge": """examples:
  fasteqa judge runs/aeqa                       # score the open answers again, the run's own judge
  fasteqa judge runs/aeqa --judge openai --prompt openeqa --set perception.openai.model=gpt-4o
  fasteqa judge runs/aeqa --judge openai --prompt my_judge.txt   # {question} {answer} {prediction}
Only llm_score and the judge provenance of open rows change; nothing is explored again.""",
    "report": """examples:
  fasteqa report runs/fast-eqa                 # rewrite summary.json and report.html
  fasteqa report runs/fast-eqa --episodes      # also redraw every episode report""",
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``fasteqa: error: ...``), examples in --help and help texts
    computed when shown (``LazyText``)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"fasteqa: error: {message} (see: {self.prog} --help)\n")
        raise SystemExit(2)

    def format_help(self) -> str:
        for action in self._actions:
            if isinstance(action.help, LazyText):
                action.help = str(action.help)
        return super().format_help()


def _sub(subs: Any, name: str, help_text: str, key: str | None = None) -> argparse.ArgumentParser:
    return subs.add_parser(
        name,
        help=help_text,
        description=help_text,
        epilog=EXAMPLES.get(key or name),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def _choice(group: Any, flag: str, names: Names, **kw: Any) -> argparse.Action:
    """An option whose choices are looked up lazily; --help still lists them."""
    action = group.add_argument(flag, choices=names, metavar=flag.lstrip("-").upper(), **kw)
    action.metavar = None  # a metavar keeps argparse from listing the choices while building
    return action


def _preset_help() -> str:
    return f"named preset: {compact_names(preset_names())} (default: fast-eqa)"


def _perception_help() -> str:
    return (
        "serve every role this backend can serve with it "
        f"({', '.join(perception_backends())}; the others keep their backend)"
    )


def _generator_help() -> str:
    from fasteqa.sim.procedural.config import GENERATOR_VERSIONS

    return (
        f"house generator version, one of {', '.join(map(str, GENERATOR_VERSIONS))} (default: "
        f"{GENERATOR_VERSIONS[-1]}, the newest); 1 regenerates a file made before rows recorded it"
    )


def _parser_backends_help() -> str:
    names = [b for b, roles in perception_backends().items() if "parser" in roles]
    names.sort(key=lambda b: b != "lexical")  # the default first
    return f"parser backend: {', '.join(names)} (default: lexical)"


def _config_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("configuration (preset, then --config, then the flags, then --set)")
    g.add_argument("--preset", default="fast-eqa", help=LazyText(_preset_help))
    g.add_argument(
        "--config",
        metavar="FILE.json",
        help="config overrides as nested JSON (a run's config.json works too)",
    )
    _choice(g, "--policy", Names(policy_names), help="exploration policy")
    g.add_argument("--perception", metavar="BACKEND", help=LazyText(_perception_help))
    g.add_argument("--seed", type=int, help="agent seed")
    g.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one value, e.g. agent.memory.k=5 (VALUE is JSON or a string); repeatable",
    )


def _sim_args(p: argparse.ArgumentParser, default_help: str) -> None:
    g = p.add_argument_group("simulator")
    _choice(
        g,
        "--sim",
        Names(simulator_kinds),
        help=f"procedural houses or habitat-sim on HM3D (default: {default_help})",
    )
    g.add_argument(
        "--hm3d-root",
        metavar="DIR",
        help="the HM3D folder holding train/, val/, minival/ (habitat; default: $FASTEQA_HM3D_ROOT)",
    )


def _common(p: argparse.ArgumentParser, dry_run: bool = True) -> None:
    p.add_argument("--quiet", "-q", action="store_true", help="no progress output (CI, scripts)")
    if dry_run:
        p.add_argument(
            "--dry-run",
            action="store_true",
            help="print the resolved configuration and the plan, run nothing",
        )


def build_parser() -> argparse.ArgumentParser:
    """The ``fasteqa`` parser with every subcommand."""
    from fasteqa import __version__

    parser = _Parser(
        prog="fasteqa",
        description="FAST-EQA embodied question answering: explore a house, "
        "answer a question, evaluate on benchmarks.",
        epilog="run 'fasteqa COMMAND --help' for the options and examples of a command",
    )
    parser.add_argument("--version", action="version", version=f"fasteqa {__version__}")
    parser.add_argument(
        "--log-level",
        choices=LOG_LEVELS,
        default="warning",
        metavar="LEVEL",
        help="log messages from LEVEL up (debug, info, warning, error) on stderr; eval, run and "
        "demo also log, from info up, to run.log in the run directory (default: warning)",
    )
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subs.required = True
    for add in (_add_demo, _add_run, _add_parse, _add_bench, _add_eval, _add_report, _add_judge):
        add(subs)
    from fasteqa.cli.tables import add_table_commands

    add_table_commands(subs, _sub, {"sim_args": _sim_args, "common": _common, "spec_list": _spec_list})
    from fasteqa.cli.perception import add_perception_commands

    add_perception_commands(subs, _sub, _Parser)
    return parser


def _add_demo(subs: Any) -> None:
    p = _sub(subs, "demo", "one procedural house, a handful of questions, FAST-EQA with learned perception")
    p.add_argument("--out", default="runs/demo", help="run directory (default: runs/demo)")
    p.add_argument("--seed", type=int, default=0, help="house seed (default: 0)")
    p.add_argument(
        "--questions", type=int, default=5, help="number of questions, one per category (default: 5)"
    )
    p.add_argument(
        "--perception",
        default="learned",
        metavar="BACKEND",
        help="perception backend for every role (default: learned, no oracle role; semantic: the "
        "ground-truth oracle)",
    )
    _common(p)


def _add_run(subs: Any) -> None:
    p = _sub(subs, "run", "answer one question in one scene")
    p.add_argument(
        "--scene",
        required=True,
        help="scene id: procedural:SEED, or habitat:SCENE (an HM3D scene, e.g. habitat:00800-TEEsavR23oF)",
    )
    p.add_argument("--question", required=True, help="the question text")
    p.add_argument("--choices", help='multiple-choice options separated by "|" (letters A, B, ... in order)')
    p.add_argument("--answer", help="the right answer (a letter, or text for open questions), to score it")
    p.add_argument(
        "--start",
        metavar="X,Y[,YAW]",
        help="start pose in metres and radians, our z-up frame (default: the scene's; in habitat "
        "on the storey with the most floor)",
    )
    p.add_argument("--out", help="run directory (default: runs/run-<time>)")
    _sim_args(p, "the kind the --scene prefix names")
    _config_args(p)
    _common(p)


def _add_parse(subs: Any) -> None:
    p = _sub(subs, "parse", "show what the question parser extracts (targets, rooms, question type)")
    p.add_argument("text", nargs="?", help="a question")
    p.add_argument("--benchmark", metavar="SPEC", help="parse every question of a benchmark instead")
    p.add_argument("--parser", default="lexical", help=LazyText(_parser_backends_help))
    p.add_argument("--json", action="store_true", help="one JSON line per question")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="perception config override, e.g. perception.openai.model=gpt-4o",
    )


def _add_bench(subs: Any) -> None:
    bench = _sub(subs, "bench", "benchmark tools: generate, info, mapping")
    bsubs = bench.add_subparsers(dest="bench_command", metavar="SUBCOMMAND", parser_class=_Parser)
    bsubs.required = True
    p = _sub(
        bsubs, "generate", "generate a procedural benchmark (questions with ground truth)", "bench generate"
    )
    p.add_argument("--houses", type=int, required=True, help="number of houses")
    p.add_argument("--seed", type=int, required=True, help="seed of the first house (then S+1, S+2, ...)")
    p.add_argument("--per-house", type=int, default=10, help="questions per house (default: 10)")
    p.add_argument("--min-rooms", type=int, default=1, metavar="N",
                   help="skip the seeds whose house has fewer than N rooms (default: 1, none skipped)")
    p.add_argument("--generator", type=int, default=None, metavar="VERSION", help=LazyText(_generator_help))
    p.add_argument("--out", required=True, metavar="FILE.jsonl", help="output file")
    _common(p)
    p = _sub(bsubs, "info", "size, categories and scenes of a benchmark", "bench info")
    p.add_argument("spec", help=LazyText(lambda: "benchmark spec: " + ", ".join(benchmark_specs())))
    p.add_argument("--json", action="store_true", help="print JSON")
    p = _sub(bsubs, "mapping", "mapping benchmark over recorded depth frames", "bench mapping")
    p.add_argument(
        "--frames", required=True, metavar="FILE.npz", help="npz with depth, K, T_world_camera, bounds"
    )
    p.add_argument("--voxel", type=float, default=0.1, help="voxel size in metres (default: 0.1)")
    p.add_argument("--out", required=True, metavar="FILE.json", help="output JSON (maps go to FILE.npz)")
    _common(p, dry_run=False)


def _spec_list() -> str:
    specs = benchmark_specs()
    return ", ".join(specs[:-1]) + f" or {specs[-1]}" if len(specs) > 1 else "".join(specs)


def _add_eval(subs: Any) -> None:
    p = _sub(subs, "eval", "evaluate on a benchmark into a resumable run directory")
    p.add_argument("--benchmark", required=True, metavar="SPEC", help=LazyText(_spec_list))
    p.add_argument("--out", required=True, metavar="DIR", help="run directory")
    p.add_argument("--limit", type=int, help="only the first N questions")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default: 1)")
    p.add_argument("--trials", type=int, default=1, help="trials per question, seeds seed+t (default: 1)")
    p.add_argument("--shard", default="0/1", metavar="I/N", help="run questions I, I+N, ... (default: 0/1)")
    p.add_argument(
        "--executor", choices=("local", "ray"), default="local", help="local processes or Ray tasks"
    )
    p.add_argument("--ray-address", help="Ray cluster address (default: RAY_ADDRESS or a local instance)")
    p.add_argument("--resume", action="store_true", help="require an existing run in DIR")
    p.add_argument(
        "--force", action="store_true", help="start over (the old results and episodes are moved aside)"
    )
    p.add_argument("--no-record", action="store_true", help="do not record episodes (no per-episode reports)")
    p.add_argument(
        "--keep-errors",
        action="store_true",
        help="keep the rows of episodes that ended in error (default: a rerun runs them again)",
    )
    p.add_argument(
        "--max-model-errors",
        type=int,
        default=3,
        metavar="N",
        help="stop after N consecutive episodes fail with the same model error (0: never; default: 3)",
    )
    p.add_argument(
        "--no-preflight",
        action="store_true",
        help="skip the check that every model endpoint answers before the first episode",
    )
    _sim_args(p, "procedural for FILE.jsonl, habitat for the HM3D benchmarks")
    _config_args(p)
    _common(p)


def _add_report(subs: Any) -> None:
    p = _sub(subs, "report", "(re)build summary.json and report.html of a run directory")
    p.add_argument("dir", help="run directory")
    p.add_argument("--episodes", action="store_true", help="also redraw every episode report")
    _common(p, dry_run=False)


def _judge_backends_help() -> str:
    names = [b for b, roles in perception_backends().items() if "judge" in roles]
    return f"judge backend: {', '.join(names)} (default: the run's perception.judge)"


def _add_judge(subs: Any) -> None:
    p = _sub(subs, "judge", "score the open answers of a run again (no exploration), rewrite its summary")
    p.add_argument("dir", help="run directory (finished or partial)")
    p.add_argument("--judge", metavar="BACKEND", help=LazyText(_judge_backends_help))
    p.add_argument(
        "--prompt",
        metavar="PROMPT",
        help="model judges: default (the judge's own), openeqa (OpenEQA-style LLM-Match, 1..5) or "
        "a template FILE with {question}, {answer}, {prediction} (and optionally {extra_answers})",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="perception config override for the judge, e.g. perception.openai.model=gpt-4o",
    )
    p.add_argument("--no-report", action="store_true", help="rewrite summary.json only, not report.html")
    _common(p, dry_run=False)
