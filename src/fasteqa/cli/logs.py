"""Logging of the command line: the ``fasteqa`` logger to stderr from ``--log-level`` up, and to
``run.log`` in a run directory while a command writes it.

Warnings and errors reach stderr as their bare message (as Python prints them without any
logging set up); debug and info lines carry their level and logger name.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from fasteqa import rundir
from fasteqa.scrub import scrub

LOGGER = "fasteqa"
FILE_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"

log = logging.getLogger(__name__)


class _StderrFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        if record.levelno >= logging.WARNING:
            return scrub(record.getMessage())
        return scrub(f"{record.levelname.lower()} {record.name}: {record.getMessage()}")


class _ScrubbingFormatter(logging.Formatter):
    """A formatter whose lines (tracebacks included) never carry an API key."""

    def format(self, record: logging.LogRecord) -> str:
        return scrub(super().format(record))


def configure_logging(level: str) -> Callable[[], None]:
    """Send the ``fasteqa`` logger's messages from ``level`` ("debug", "info", "warning",
    "error") up to stderr; return the function that undoes it."""
    logger = logging.getLogger(LOGGER)
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(level.upper())
    handler.setFormatter(_StderrFormatter())
    old_level = logger.level
    logger.addHandler(handler)
    logger.setLevel(handler.level)

    def restore() -> None:
        logger.removeHandler(handler)
        logger.setLevel(old_level)

    return restore


class _RunLogHandler(logging.Handler):
    """Appends to run.log once its run directory exists; records from before wait in memory, so
    a command refused before it writes anything leaves no directory behind."""

    def __init__(self, path: Path, level: int):
        super().__init__(level)
        self.path = path
        self.setFormatter(_ScrubbingFormatter(FILE_FORMAT))
        self._pending: list[str] = []
        self._file: TextIO | None = None

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self._pending.append(self.format(record) + "\n")
            self._write_pending()
        except Exception:  # noqa: BLE001 - logging must not fail the run (logging's own rule)
            self.handleError(record)

    def _write_pending(self) -> None:
        if self._file is None:
            if not self.path.parent.is_dir():
                return
            self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        self._file.write("".join(self._pending))
        self._file.flush()
        self._pending.clear()

    def close(self) -> None:
        self.acquire()
        try:
            self._write_pending()
            if self._file is not None:
                self._file.close()
                self._file = None
        finally:
            self.release()
        super().close()


@contextmanager
def run_log(out_dir: str | Path, command: str) -> Iterator[Path]:
    """Append the ``fasteqa`` logger's messages, from info up (or lower when ``--log-level``
    asks for it), to ``run.log`` in ``out_dir`` while the block runs (from when the directory
    exists; nothing is written when the block never creates it)."""
    path = Path(out_dir) / rundir.RUN_LOG
    logger = logging.getLogger(LOGGER)
    old_level = logger.level
    level = min(logger.getEffectiveLevel(), logging.INFO)
    handler = _RunLogHandler(path, level)
    logger.addHandler(handler)
    logger.setLevel(level)
    try:
        from fasteqa import __version__

        log.info("fasteqa %s: %s", __version__, command)
        yield path
    finally:
        logger.removeHandler(handler)
        handler.close()
        logger.setLevel(old_level)
