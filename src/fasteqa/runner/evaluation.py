"""The crash-safe evaluation runner behind ``fasteqa eval`` (docs/formats.md §2); its public
names are re-exported by ``fasteqa.evaluate``, which the command line and users import, while the
tables (ablate, merge, rejudge) call this module directly.

``run_evaluation`` loads a benchmark, works out which (question, trial) episodes are still missing
from the run directory, runs them (in this process, a spawn pool, or on Ray), appends one row per
finished episode to results.jsonl, and writes summary.json (and the run report, when one is
asked for through ``EvalOptions.run_report``) at the end. The same
call on the same directory resumes: finished episodes are skipped, a torn last line is dropped,
and a different configuration (or simulator) is refused unless ``force`` (which always starts
over, moving the old results aside). A run whose config.json predates some config fields resumes
when those fields are at their defaults now.

The simulator (``fasteqa.runner.simulators.SimulatorChoice``: the procedural houses, or
habitat-sim on an HM3D folder) is chosen by the caller; for habitat every scene is looked up and
habitat-sim imported before anything is written, so a wrong folder is one error, not one failed
episode per question.

Worker-side code (building the simulator, perception and agent, running one episode and turning
its ``EpisodeResult`` into a row) lives in ``fasteqa.runner.worker``; this module only plans,
collects and judges the open answers as their rows arrive (``fasteqa.runner.judging``). Neither
imports the reports: the caller names the functions that draw them (``EvalOptions.episode_report``
and ``run_report``; the command line passes ``fasteqa.report``'s).
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fasteqa import __version__, rundir
from fasteqa.config import FastEQAConfig, check_choice
from fasteqa.errors import ConfigError
from fasteqa.progress import Progress
from fasteqa.registry import load_target
from fasteqa.runner.checks import check_streak, hf_resources, preflight, with_measured_speed
from fasteqa.runner.executors import EXECUTORS, SerialExecutor, make_executor
from fasteqa.runner.jobs import DEFAULT_COMPONENTS, EpisodeJob, episode_keys, select_questions, trial_seed
from fasteqa.runner.judging import run_scorer
from fasteqa.runner.resume import complete_config
from fasteqa.runner.rows import error_row
from fasteqa.runner.simulators import SimulatorChoice, check_scenes, with_house_generator
from fasteqa.runner.worker import release_cached, run_episode
from fasteqa.scrub import register_config
from fasteqa.types import Question


@dataclass(frozen=True)
class EvalOptions:
    """How to run an evaluation (none of these change the results, so none is part of the run's
    identity: a rerun may use other workers, limits, shards or more trials)."""

    limit: int | None = None
    """Only the first N questions of the benchmark (before sharding)."""
    trials: int = 1
    """Episodes per question; trial t runs with seed config.seed + t (paper: 3 trials)."""
    shard: tuple[int, int] = (0, 1)
    """(i, n): run only questions i, i+n, i+2n, ... (0-based i), e.g. one shard per machine."""
    workers: int = 1
    """Local worker processes (1: run in this process)."""
    executor: str = "local"
    """"local" (this process or a spawn pool of ``workers``) or "ray" (Ray tasks)."""
    ray_address: str | None = None
    """Ray cluster address for executor "ray" (None: RAY_ADDRESS or a local instance)."""
    resume: bool = False
    """Require an existing run in the output directory (a rerun resumes either way)."""
    force: bool = False
    """Start over, also when the directory holds a run with another configuration (the old
    results.jsonl, retried.jsonl and episodes/ are kept as results.<time>.jsonl, ...)."""
    record: bool = True
    """Record each episode (maps, views, memory images, step log) in episodes/."""
    episode_report: str | None = None
    """"module:function" (a ``fasteqa.rundir.recorder.EpisodeDrawer``) that draws each recorded
    episode's report, called in the worker with the episode folder (None: no episode report)."""
    run_report: str | None = None
    """"module:function" (a ``RunReportWriter``) that writes the run report at the end, after
    summary.json (None: no run report)."""
    report: bool = True
    """Write the run report named by ``run_report`` at the end (False: skip it)."""
    components: str = DEFAULT_COMPONENTS
    """"module:function" returning the ``Components`` that build simulator, perception and agent
    in a worker (another simulator backend, or a test double)."""
    keep_errors: bool = False
    """Keep the rows of episodes that ended in error (False: they are run again on a rerun)."""
    max_model_errors: int = 3
    """Stop the run after this many consecutive episodes failed with the same model error (same
    role and kind of failure); 0: never stop."""
    preflight: bool = True
    """Before the first episode, check that every model endpoint the config uses answers a minimal
    request (and that its key variable is set)."""

    def __post_init__(self) -> None:
        if self.limit is not None and (
            isinstance(self.limit, bool) or not isinstance(self.limit, int) or self.limit < 1
        ):
            raise ConfigError(f"limit must be None or an integer >= 1, got {self.limit!r}")
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ConfigError(f"trials must be an integer >= 1, got {self.trials!r}")
        i, n = self.shard
        if not (isinstance(i, int) and isinstance(n, int) and n >= 1 and 0 <= i < n):
            raise ConfigError(f"shard must be (i, n) with 0 <= i < n, got {self.shard!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ConfigError(f"workers must be an integer >= 1, got {self.workers!r}")
        check_choice("executor", self.executor, EXECUTORS)
        if (
            isinstance(self.max_model_errors, bool)
            or not isinstance(self.max_model_errors, int)
            or self.max_model_errors < 0
        ):
            raise ConfigError(f"max_model_errors must be an integer >= 0, got {self.max_model_errors!r}")
        for name in ("components", "episode_report", "run_report"):
            value = getattr(self, name)
            if value is not None and ":" not in value:
                raise ConfigError(f"{name} must be 'module:function', got {value!r}")


def parse_shard(text: str) -> tuple[int, int]:
    """``"2/4"`` -> (2, 4); ConfigError naming the value otherwise."""
    try:
        i, n = (int(p) for p in text.split("/"))
    except ValueError as e:
        raise ConfigError(f"shard must look like i/n (e.g. 0/4), got {text!r}") from e
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"shard i/n needs 0 <= i < n, got {text!r}")
    return i, n


@dataclass(frozen=True)
class EvalOutcome:
    """What a call to ``run_evaluation`` did."""

    out_dir: Path
    rows: list[dict[str, Any]]
    """Every row of the run directory (this call's and earlier ones'), sorted by (trial, id)."""
    summary: dict[str, Any]
    n_run: int
    """Episodes run by this call."""
    n_skipped: int
    """Episodes skipped because results.jsonl already had them."""
    wall_time_s: float


def run_config(
    benchmark: str,
    config: FastEQAConfig,
    simulator: SimulatorChoice | None = None,
    questions: Sequence[Question] | None = None,
) -> dict[str, Any]:
    """What config.json holds: the run's identity (the benchmark's content hash, resolved config,
    simulator kind) and provenance (the benchmark spec and resolved path, the HM3D folder,
    version, git SHA, prompt hashes) and the oracle roles (served by the simulator's ground truth)."""
    sim = simulator or SimulatorChoice()
    sha, path = rundir.benchmark_identity(benchmark, questions)
    try:
        from fasteqa.perception.shared.prompt_sets import PromptSet

        hashes: dict[str, str] | None = PromptSet(config.perception.prompt_set).hashes()
    except ImportError:
        hashes = None
    return {
        "benchmark": benchmark,
        "benchmark_sha256": sha,
        "benchmark_path": path,
        "config": config.to_dict(),
        "simulator": sim.kind,
        "hm3d_root": sim.hm3d_root,
        "fasteqa_version": __version__,
        "git_sha": rundir.git_sha(),
        "prompt_hashes": hashes,
        "oracle_roles": list(config.oracle_roles),
        "created_utc": rundir.utc_now(),
    }


@dataclass(frozen=True)
class EvalPlan:
    """What ``run_evaluation`` would do (``fasteqa eval --dry-run``); nothing is written."""

    n_questions: int
    n_episodes: int
    n_done: int
    conflict: str | None
    """Why the output directory's run would be refused (another configuration), else None."""


def _load_and_select(
    benchmark: str, questions: Sequence[Question] | None, opts: EvalOptions
) -> tuple[Sequence[Question], list[Question]]:
    """The benchmark's questions (loaded unless given) and the ones this run selects."""
    if questions is None:
        from fasteqa.bench import load_benchmark

        questions = load_benchmark(benchmark)
    return questions, select_questions(questions, opts.limit, opts.shard)


def plan_evaluation(
    benchmark: str,
    out_dir: str | Path,
    config: FastEQAConfig,
    options: EvalOptions | None = None,
    questions: Sequence[Question] | None = None,
    simulator: SimulatorChoice | None = None,
) -> EvalPlan:
    """Count the episodes a run would do and check the output directory and (for habitat) the
    scenes, without writing."""
    opts = options or EvalOptions()
    out = Path(out_dir)
    questions, selected = _load_and_select(benchmark, questions, opts)
    config = with_house_generator(config, questions)
    check_scenes(simulator or SimulatorChoice(), selected)
    wanted = episode_keys(selected, opts.trials)
    conflict, done = None, set()
    saved = rundir.read_config(out)
    if saved is not None:
        conflict, _ = rundir.resume_difference(
            saved, run_config(benchmark, config, simulator, questions), complete_config
        )
        if conflict is None:
            rows = rundir.read_results(out / rundir.RESULTS_JSONL)
            done = {rundir.row_key(r) for r in rows if opts.keep_errors or not r.get("error")} & wanted
    return EvalPlan(len(selected), len(wanted), len(done), conflict)


def run_evaluation(
    benchmark: str,
    out_dir: str | Path,
    config: FastEQAConfig,
    options: EvalOptions | None = None,
    progress: Progress | None = None,
    questions: Sequence[Question] | None = None,
    simulator: SimulatorChoice | None = None,
) -> EvalOutcome:
    """Run (or resume) an evaluation of ``config`` on ``benchmark`` into ``out_dir``.

    benchmark: a spec for ``fasteqa.bench.load_benchmark`` (also recorded in config.json);
    ``questions`` may be passed to skip loading it. ``progress``: where to report (None: quiet).
    ``simulator``: which simulator loads the scenes (None: the procedural houses).
    Raises ``ConfigError`` when ``out_dir`` holds a run with another configuration (see
    ``EvalOptions.force``), ``SceneError`` / ``BackendNotInstalled`` when habitat cannot load the
    scenes; an exception inside an episode only marks that episode's row.
    """
    opts = options or EvalOptions()
    sim = simulator or SimulatorChoice()
    t0 = time.perf_counter()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a run directory")
    questions, selected = _load_and_select(benchmark, questions, opts)
    config = with_house_generator(config, questions)
    if not questions:
        raise ConfigError(f"benchmark {benchmark} holds no questions")
    if not selected:
        raise ConfigError(f"--shard {opts.shard[0]}/{opts.shard[1]} selects no question of {benchmark}")
    check_scenes(sim, selected)
    register_config(config)
    with rundir.RunLock(out):
        return _run_locked(benchmark, out, config, opts, progress, questions, selected, sim, t0)


def _run_locked(
    benchmark: str,
    out: Path,
    config: FastEQAConfig,
    opts: EvalOptions,
    progress: Progress | None,
    questions: Sequence[Question],
    selected: Sequence[Question],
    sim: SimulatorChoice,
    t0: float,
) -> EvalOutcome:
    done_rows = rundir.prepare(
        out,
        run_config(benchmark, config, sim, questions),
        force=opts.force,
        must_exist=opts.resume,
        keep_errors=opts.keep_errors,
        wanted=episode_keys(selected, opts.trials),
        complete=complete_config,
    )
    done = {rundir.row_key(r) for r in done_rows}
    tasks = _episode_tasks(out, config, opts, sim, selected, done)
    prog = progress or Progress(len(tasks), quiet=True)
    prog.total = len(tasks)
    if len(tasks) < len(selected) * opts.trials:
        prog.message(
            f"resuming {out}: {len(selected) * opts.trials - len(tasks)} episodes already done, "
            f"{len(tasks)} to run"
        )
    if tasks and opts.preflight:
        checks = preflight(config)
        for check in checks:
            prog.message(check.line)
        measured = with_measured_speed(config, checks)  # derived timeouts (config.json: as configured)
        if measured is not config:
            tasks = [dataclasses.replace(t, config=measured) for t in tasks]
    # Open answers are judged here as rows arrive: this process alone writes the judge cache.
    scorer = run_scorer(out, config, opts.components, [t.question for t in tasks]) if tasks else None
    num_gpus, copies = hf_resources(config, opts)
    if copies:
        prog.message(copies)

    streak: list[tuple[Any, ...]] = []

    with rundir.ResultsWriter(out / rundir.RESULTS_JSONL) as writer:

        def on_result(task: EpisodeJob, row: dict) -> None:
            if scorer is not None:
                row = scorer.score_row(row)
            writer.append(row)
            prog.episode_done(
                task.label,
                row.get("correct"),
                row.get("error"),
                detail=f"{row.get('steps')} steps" if not row.get("error") else row["error"][:80],
            )
            check_streak(streak, row, opts.max_model_errors)

        def on_failure(task: EpisodeJob, exc: BaseException) -> None:
            on_result(task, error_row(task, exc))

        executor = make_executor(opts.executor, opts.workers, opts.ray_address, num_gpus=num_gpus)
        try:
            executor.run(tasks, run_episode, on_result, on_failure, on_step=prog.step)
        except BaseException:
            # Stopped (a signal, the circuit breaker): the finished rows are in results.jsonl;
            # the summary (not the report: it can take a while) is written before leaving.
            prog.close()
            with contextlib.suppress(Exception):
                finalize(out)
            raise
        finally:
            prog.close()
            if isinstance(executor, SerialExecutor):
                release_cached()

    writer = load_target(opts.run_report) if opts.report and opts.run_report else None
    rows, summary = finalize(out, write_report=writer)
    return EvalOutcome(out, rows, summary, len(tasks), len(done), time.perf_counter() - t0)


def _episode_tasks(
    out: Path,
    config: FastEQAConfig,
    opts: EvalOptions,
    sim: SimulatorChoice,
    selected: Sequence[Question],
    done: set[tuple[str, int]],
) -> list[EpisodeJob]:
    """The (question, trial) episodes of ``selected`` not in ``done``, trial by trial."""
    return [
        EpisodeJob(
            question=q,
            trial=t,
            seed=trial_seed(config.seed, t),
            config=config,
            episode_dir=str(out / rundir.EPISODES_DIR / rundir.episode_dir_name(q.question_id, t))
            if opts.record
            else None,
            components=opts.components,
            simulator=sim,
            episode_report=opts.episode_report,
        )
        for t in range(opts.trials)
        for q in selected
        if (q.question_id, t) not in done
    ]


RunReportWriter = Callable[..., object]
"""Writes a run's report: ``f(out_dir, rows=rows, summary=summary)``
(``fasteqa.report.run.write_run_report``)."""


def finalize(
    out_dir: str | Path, write_report: RunReportWriter | None = None
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """(Re)write summary.json from results.jsonl (``rundir.load_rows``,
    ``bench.metrics.summarize_rows``) and, with ``write_report``, the run report."""
    from fasteqa.bench.metrics import summarize_rows

    out = Path(out_dir)
    rows = rundir.load_rows(out)
    summary = summarize_rows(rows)
    rundir.write_json_atomic(out / rundir.SUMMARY_JSON, summary)
    if write_report is not None:
        write_report(out, rows=rows, summary=summary)
    return rows, summary
