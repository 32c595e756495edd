"""The ``fasteqa`` command line (docs/commands.md). ``fasteqa COMMAND --help`` shows examples.

Exit codes: 0 when every episode is done, 1 when any episode ended in error (or the run was
stopped by the circuit breaker), 2 for bad input (printed as one line, ``fasteqa: error:
<message>``), 130 / 143 when stopped by SIGINT (Ctrl-C) / SIGTERM. Progress goes to stderr
(``--quiet`` silences it); results go to stdout; log messages go to stderr from ``--log-level``
up (and to each run directory's run.log).

The wing: ``parser`` (arguments and examples), ``choices`` (the names each family offers),
``options`` (arguments -> configuration), ``commands`` (eval, run, demo, report), ``judging``
(judge), ``tools`` (parse, bench), ``perception`` (perception train and evaluate), ``tables``
(merge, compare, ablate, export) and ``logs``.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence

from fasteqa.cli.options import parse_overrides, resolve_config
from fasteqa.cli.parser import build_parser
from fasteqa.errors import FastEQAError, Interrupted

__all__ = ["build_parser", "main", "parse_overrides", "resolve_config"]


def _handler(command: str) -> Callable[..., int | None]:
    from fasteqa.cli import commands, judging, perception, tables, tools

    name = "cmd_" + command.replace("-", "_")
    for module in (commands, judging, perception, tools):
        if hasattr(module, name):
            return getattr(module, name)
    return getattr(tables, name)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fasteqa``; returns the exit code."""
    from fasteqa.cli.logs import configure_logging

    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for run.log
    restore = configure_logging(args.log_level)
    restore_signals = _stop_on_signals()
    try:
        return int(_handler(args.command)(args) or 0)
    except FastEQAError as e:
        sys.stderr.write(f"fasteqa: error: {_one_line(e)}\n")
        return 2
    except OSError as e:
        where = f": {e.filename}" if getattr(e, "filename", None) else ""
        sys.stderr.write(f"fasteqa: error: {e.strerror or e}{where}\n")
        return 2
    except Interrupted as e:
        name = "SIGTERM" if e.signum == signal.SIGTERM else "SIGINT"
        sys.stderr.write(f"\nfasteqa: stopped by {name}; finished episodes are kept, rerun to go on\n")
        if argv is None:
            # The program is about to exit: a further Ctrl-C must not interrupt the interpreter's
            # shutdown (which would print a traceback), so the signals stay ignored.
            restore_signals = _keep_ignoring
        return 128 + int(e.signum)
    except KeyboardInterrupt:
        sys.stderr.write("\nfasteqa: interrupted; finished episodes are kept, rerun to go on\n")
        return 130
    finally:
        restore_signals()
        restore()


def _keep_ignoring() -> None:
    pass


def _stop_on_signals() -> Callable[[], None]:
    """SIGINT and SIGTERM raise ``Interrupted`` in the main thread (the runner then stops its
    workers, keeps the finished rows and writes the summary); a second signal while that clean-up
    runs is ignored. Returns the function that puts the old handlers back."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def handler(signum: int, frame: object) -> None:
        for s in old:
            signal.signal(s, signal.SIG_IGN)
        raise Interrupted(signum)

    for s in old:
        signal.signal(s, handler)

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)

    return restore


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__
