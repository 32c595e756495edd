"""The public face of the evaluation runner behind ``fasteqa eval`` (docs/formats.md §2).

``run_evaluation`` loads a benchmark, runs the (question, trial) episodes still missing from the
run directory and writes results.jsonl and summary.json; a rerun on the same directory resumes.
The code lives in ``fasteqa.runner.evaluation`` (planning, running, finalizing) and the runner's
helpers; this module names what the command line and users import, so that code inside the
package (``fasteqa.tables``: ablate, merge, rejudge) calls the runner directly and never comes
back up here.
"""

from __future__ import annotations

from fasteqa.runner.checks import hf_resources, preflight
from fasteqa.runner.evaluation import (
    EvalOptions,
    EvalOutcome,
    EvalPlan,
    RunReportWriter,
    complete_config,
    finalize,
    parse_shard,
    plan_evaluation,
    run_config,
    run_evaluation,
)
from fasteqa.runner.simulators import SimulatorChoice

__all__ = [
    "EvalOptions",
    "EvalOutcome",
    "EvalPlan",
    "RunReportWriter",
    "SimulatorChoice",
    "complete_config",
    "finalize",
    "hf_resources",
    "parse_shard",
    "plan_evaluation",
    "preflight",
    "run_config",
    "run_evaluation",
]
