"""The ``fasteqa`` command line (docs/commands.md). ``fasteqa COMMAND --help`` shows examples.

Errors the user can fix are printed as one line, ``fasteqa: error: <message>``, with exit code 2;
Ctrl-C exits with 130. Progress goes to stderr (``--quiet`` silences it); results go to stdout;
log messages go to stderr from ``--log-level`` up (and to each run directory's run.log).

The wing: ``parser`` (arguments and examples), ``choices`` (the names each family offers),
``options`` (arguments -> configuration), ``commands`` (eval, run, demo, report), ``tools``
(parse, bench) and ``logs``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from fasteqa.cli.options import parse_overrides, resolve_config
from fasteqa.cli.parser import build_parser
from fasteqa.errors import FastEQAError

__all__ = ["build_parser", "main", "parse_overrides", "resolve_config"]


def _handler(command: str) -> Callable[..., int | None]:
    from fasteqa.cli import commands, tools

    name = "cmd_" + command.replace("-", "_")
    return getattr(commands, name, None) or getattr(tools, name)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fasteqa``; returns the exit code."""
    from fasteqa.cli.logs import configure_logging

    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for run.log
    restore = configure_logging(args.log_level)
    try:
        return int(_handler(args.command)(args) or 0)
    except FastEQAError as e:
        sys.stderr.write(f"fasteqa: error: {_one_line(e)}\n")
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as e:
        sys.stderr.write(f"fasteqa: error: {e.strerror or e}: {e.filename}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("\nfasteqa: interrupted\n")
        return 130
    finally:
        restore()


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__
