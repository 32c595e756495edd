"""Where episodes run: in this process, in a pool of spawned worker processes, or as Ray tasks.

All executors take the same arguments and report the same way, so a run gives the same
results.jsonl whichever one it used. Results are handed to ``on_result`` in the parent process,
which is the only writer of the run directory's results.

The episode function ``fn(task, step_sink)`` must be a module-level function (it is pickled by
reference); it returns a JSON-able row and records its own exceptions in the row. ``step_sink``
(``(label, step, max_steps) -> None`` or None) reports step progress; the local pool forwards it
through a queue, Ray tasks do not report steps.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import queue
import signal
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from fasteqa.config import check_choice
from fasteqa.errors import BackendNotInstalled, ConfigError
from fasteqa.scrub import scrub

EXECUTORS = ("local", "ray")

StepSink = Callable[[str, int, int], None]
EpisodeFn = Callable[[Any, "StepSink | None"], dict]
OnResult = Callable[[Any, dict], None]
OnFailure = Callable[[Any, BaseException], None]


class Executor(Protocol):
    def run(
        self,
        tasks: Sequence[Any],
        fn: EpisodeFn,
        on_result: OnResult,
        on_failure: OnFailure,
        on_step: StepSink | None = None,
    ) -> None:
        """Run ``fn`` on every task; call ``on_result(task, row)`` in this process as each finishes,
        ``on_failure(task, exc)`` for a task whose worker died or that could not be run at all."""
        ...


class SerialExecutor:
    """Runs episodes one after the other in this process (no pickling; steps reported directly)."""

    def run(
        self,
        tasks: Sequence[Any],
        fn: EpisodeFn,
        on_result: OnResult,
        on_failure: OnFailure,
        on_step: StepSink | None = None,
    ) -> None:
        for task in tasks:
            on_result(task, fn(task, on_step))


# ----------------------------------------------------------------------------- local process pool

_STEP_QUEUE: Any = None  # set in each pool worker by _init_worker


def parent_logging() -> tuple[int, list[tuple[str, int]]]:
    """The ``fasteqa`` logger's level and the files its handlers append to (run.log), so that
    worker processes log where the parent does."""
    logger = logging.getLogger("fasteqa")
    files = []
    for h in logger.handlers:
        path = getattr(h, "path", None) or getattr(h, "baseFilename", None)
        if path:
            files.append((str(path), h.level))
    return logger.getEffectiveLevel(), files


class _ScrubbingFormatter(logging.Formatter):
    """A formatter whose lines never carry an API key (``fasteqa.scrub``)."""

    def format(self, record: logging.LogRecord) -> str:
        return scrub(super().format(record))


def _configure_worker_logging(level: int, files: list[tuple[str, int]]) -> None:
    """In a worker: the parent's level, debug and info lines to stderr, every line to run.log."""
    logger = logging.getLogger("fasteqa")
    logger.setLevel(level)
    line = "%(levelname)s %(name)s [worker %(process)d]: %(message)s"
    if level < logging.WARNING:  # warnings reach stderr on their own (logging's last resort)
        handler = logging.StreamHandler()
        handler.setLevel(level)
        handler.setFormatter(_ScrubbingFormatter(line))
        logger.addHandler(handler)
    for path, file_level in files:
        if os.path.isdir(os.path.dirname(path) or "."):
            file_handler = logging.FileHandler(path, mode="a", encoding="utf-8")
            file_handler.setLevel(file_level)
            file_handler.setFormatter(_ScrubbingFormatter("%(asctime)s " + line))
            logger.addHandler(file_handler)


def _init_worker(step_queue: Any, env: dict[str, str], log_setup: tuple[int, list] | None = None) -> None:
    global _STEP_QUEUE
    _STEP_QUEUE = step_queue
    os.environ.update(env)
    if log_setup is not None:
        _configure_worker_logging(*log_setup)
    # Ctrl-C reaches the whole process group: only the parent handles it (it stops the workers,
    # keeps the finished rows and writes the summary), so a worker never dies half-way on its own.
    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _queue_sink(label: str, step: int, max_steps: int) -> None:
    if _STEP_QUEUE is not None:
        # Progress is best effort and must never fail an episode.
        with contextlib.suppress(queue.Full, OSError, ValueError):
            _STEP_QUEUE.put_nowait((label, step, max_steps))


def _pool_call(fn: EpisodeFn, task: Any, report_steps: bool) -> dict:
    return fn(task, _queue_sink if report_steps else None)


class LocalPoolExecutor:
    """A pool of ``workers`` processes started with the "spawn" method.

    Spawn, not fork: every worker creates its own OpenGL context, and forking a process that holds
    one is undefined behaviour. At most ``workers`` episodes are in flight, so when a worker dies
    (a segfault in a driver, the OOM killer) the suspects are known: they are rerun one at a time
    in a fresh single-worker pool, and the one that kills its worker again is reported through
    ``on_failure`` while the others complete normally.
    """

    def __init__(self, workers: int, threads_per_worker: int = 1):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        # BLAS / numba threads per worker, so that N workers do not oversubscribe the cores.
        n = str(threads_per_worker)
        self.env = {
            k: os.environ.get(k, n)
            for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
        }

    def run(
        self,
        tasks: Sequence[Any],
        fn: EpisodeFn,
        on_result: OnResult,
        on_failure: OnFailure,
        on_step: StepSink | None = None,
    ) -> None:
        ctx = multiprocessing.get_context("spawn")
        step_queue = ctx.Queue(maxsize=10_000) if on_step is not None else None
        stop = threading.Event()
        drain = None
        if step_queue is not None:
            drain = threading.Thread(target=_drain, args=(step_queue, on_step, stop), daemon=True)
            drain.start()
        try:
            suspects = self._run_pool(list(tasks), fn, on_result, self.workers, ctx, step_queue)
            for task in suspects:  # each alone: a second death is this task's own doing
                again = self._run_pool([task], fn, on_result, 1, ctx, step_queue)
                if again:
                    on_failure(task, RuntimeError("the worker process died while running this episode"))
        finally:
            stop.set()
            if drain is not None:
                drain.join(timeout=2)
            if step_queue is not None:
                step_queue.close()
                step_queue.cancel_join_thread()

    def _run_pool(
        self, tasks: list[Any], fn: EpisodeFn, on_result: OnResult, workers: int, ctx: Any, step_queue: Any
    ) -> list[Any]:
        """Run tasks with at most ``workers`` in flight; return the tasks in flight when the pool broke."""
        pending = list(reversed(tasks))
        in_flight: dict[Future, Any] = {}
        broken: list[Any] = []
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init_worker,
            initargs=(step_queue, self.env, parent_logging()),
        )
        try:
            while pending or in_flight:
                while pending and len(in_flight) < workers and not broken:
                    task = pending.pop()
                    try:
                        in_flight[pool.submit(_pool_call, fn, task, step_queue is not None)] = task
                    except BrokenProcessPool:
                        pending.append(task)
                        broken.append(None)
                        break
                if not in_flight:
                    break
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = in_flight.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        broken.append(task)
                        continue
                    on_result(task, row)
                if broken:
                    # The pool is unusable: everything still in flight is a suspect too.
                    for fut, task in list(in_flight.items()):
                        try:
                            on_result(task, fut.result())
                        except BrokenProcessPool:
                            broken.append(task)
                    in_flight.clear()
                    break
        except BaseException:
            # Interrupted (a signal, the circuit breaker): keep what already finished, then stop
            # the workers themselves so that none outlives the run.
            for fut, task in list(in_flight.items()):
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    with contextlib.suppress(Exception):
                        on_result(task, fut.result())
            terminate_pool(pool)
            raise
        pool.shutdown(wait=True)
        suspects = [t for t in broken if t is not None]
        if broken:
            # Tasks never started go to a fresh pool; the suspects are returned to the caller.
            suspects += (
                self._run_pool(list(reversed(pending)), fn, on_result, workers, ctx, step_queue)
                if pending
                else []
            )
        return suspects


def terminate_pool(pool: ProcessPoolExecutor, grace_s: float = 3.0) -> None:
    """Stop a process pool now: pending work cancelled, every worker terminated (then killed when
    it does not exit within ``grace_s``) and reaped."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(grace_s)
            if p.is_alive():
                p.kill()
                p.join(1.0)


def _drain(step_queue: Any, on_step: StepSink, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            label, step, max_steps = step_queue.get(timeout=0.2)
        except queue.Empty:
            continue
        except (OSError, EOFError, ValueError):
            return
        on_step(label, step, max_steps)


# ----------------------------------------------------------------------------- Ray


class RayExecutor:
    """Episodes as Ray tasks (``pip install 'fasteqa[ray]'``).

    Joins the running Ray instance when there is one (``ray.init`` already called), else connects
    to ``address`` (or ``RAY_ADDRESS``; None starts a local instance). Each task asks for
    ``num_cpus`` CPUs; at most ``max_in_flight`` are submitted at once (default: twice the
    cluster's CPUs) so that results stream back and are written as they finish. ``num_gpus`` > 0
    makes each task ask for that many GPUs (an ``hf`` backend on CUDA), so that Ray places the
    tasks, and the model copies they load, on GPU nodes and runs at most one per GPU.
    """

    def __init__(
        self,
        address: str | None = None,
        num_cpus: float = 1.0,
        max_in_flight: int | None = None,
        num_gpus: float = 0.0,
    ):
        self.address = address
        self.num_cpus = num_cpus
        self.num_gpus = num_gpus
        self.max_in_flight = max_in_flight

    def run(
        self,
        tasks: Sequence[Any],
        fn: EpisodeFn,
        on_result: OnResult,
        on_failure: OnFailure,
        on_step: StepSink | None = None,
    ) -> None:
        try:
            import ray
        except ImportError as e:
            raise BackendNotInstalled("ray (for --executor ray)", "ray") from e
        if not ray.is_initialized():
            ray.init(
                address=self.address or os.environ.get("RAY_ADDRESS"),
                include_dashboard=False,
                log_to_driver=False,
            )
        resources = {"num_cpus": self.num_cpus}
        if self.num_gpus > 0:
            resources["num_gpus"] = self.num_gpus
        remote = ray.remote(max_retries=1, **resources)(_ray_call)
        limit = self.max_in_flight or max(1, int(2 * ray.cluster_resources().get("CPU", 1)))
        pending = list(reversed(tasks))
        in_flight: dict[Any, Any] = {}
        try:
            while pending or in_flight:
                while pending and len(in_flight) < limit:
                    task = pending.pop()
                    in_flight[remote.remote(fn, task)] = task
                ready, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in ready:
                    task = in_flight.pop(ref)
                    try:
                        row = ray.get(ref)
                    except (ray.exceptions.RayError, OSError) as e:
                        on_failure(task, e)
                        continue
                    on_result(task, row)
        except BaseException:
            # Interrupted (a signal, the circuit breaker): the tasks still running are cancelled.
            for ref in in_flight:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise


def _ray_call(fn: EpisodeFn, task: Any) -> dict:
    return fn(task, None)


def make_executor(
    name: str, workers: int = 1, ray_address: str | None = None, num_gpus: float = 0.0
) -> Executor:
    """``local`` (in this process when ``workers`` is 1, else a spawn pool) or ``ray`` (each task
    asking for ``num_gpus`` GPUs when > 0)."""
    check_choice("executor", name, EXECUTORS)
    if name == "ray":
        return RayExecutor(address=ray_address, num_gpus=num_gpus)
    return SerialExecutor() if workers == 1 else LocalPoolExecutor(workers)
