"""Progress on stderr: episodes done, success so far, ETA, and the step of the running episodes.

On a terminal one status line is redrawn in place; elsewhere (CI logs, pipes) one line is printed
per finished episode and step updates are left out. ``quiet`` prints nothing at all. Finished
episodes and messages are also logged (logger ``fasteqa.progress``, level info), quiet or not, so
a run's run.log has them.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Mapping
from typing import TextIO

log = logging.getLogger(__name__)


def format_duration(seconds: float | None) -> str:
    """``75.2`` -> ``"1m15s"``; ``None`` -> ``"?"``."""
    if seconds is None or seconds != seconds or seconds < 0:
        return "?"
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Progress:
    """Episode and step progress of a run. Thread-safe; call ``close`` at the end.

    ``total``: episodes this invocation will run (already finished ones are not counted).
    """

    def __init__(
        self,
        total: int,
        label: str = "eval",
        stream: TextIO | None = None,
        quiet: bool = False,
        interactive: bool | None = None,
        min_interval_s: float = 0.2,
        unit: str = "episodes",
        show_success: bool = True,
    ):
        self.total = int(total)
        self.label = label
        self.unit = unit
        self.show_success = show_success
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.interactive = (
            interactive if interactive is not None else bool(getattr(self.stream, "isatty", lambda: False)())
        )
        self.min_interval_s = min_interval_s
        self.done = 0
        self.correct = 0
        self.scored = 0
        self.errors = 0
        self.steps: dict[str, tuple[int, int]] = {}  # running episode -> (step, max_steps)
        self._t0 = time.monotonic()
        self._last_draw = 0.0
        self._lock = threading.Lock()
        self._drawn = False

    # ------------------------------------------------------------------ updates
    def step(self, episode: str, step: int, max_steps: int) -> None:
        """A running episode reached ``step`` of ``max_steps``."""
        with self._lock:
            self.steps[episode] = (int(step), int(max_steps))
            self._draw(force=False)

    def episode_done(
        self, episode: str, correct: bool | None, error: str | None = None, detail: str = ""
    ) -> None:
        """An episode finished; ``correct`` None when it has no right/wrong (open answers)."""
        with self._lock:
            self.steps.pop(episode, None)
            self.done += 1
            if error:
                self.errors += 1
            elif correct is not None:
                self.scored += 1
                self.correct += int(bool(correct))
            verdict = None if correct is None else bool(correct)
            mark = "error" if error else {True: "correct", False: "wrong", None: "done"}[verdict]
            extra = f"  {detail}" if detail else ""
            line = f"{self.label} [{self.done}/{self.total}] {episode}: {mark}{extra}"
            log.info("%s", line)
            if self.quiet:
                return
            if not self.interactive:
                self.stream.write(f"{line}  ({self._stats()})\n")
                self.stream.flush()
            else:
                self._draw(force=True)

    def message(self, text: str) -> None:
        """A line of its own (the status line is redrawn below it)."""
        log.info("%s", text.rstrip("\n"))
        with self._lock:
            if self.quiet:
                return
            self._clear()
            self.stream.write(text.rstrip("\n") + "\n")
            self.stream.flush()
            self._draw(force=True)

    def close(self) -> None:
        with self._lock:
            if self.quiet:
                return
            if self.interactive and self._drawn:
                self._draw(force=True)
                self.stream.write("\n")
            self.stream.flush()

    # ------------------------------------------------------------------ drawing
    def eta_s(self) -> float | None:
        if self.done == 0:
            return None
        elapsed = time.monotonic() - self._t0
        return elapsed / self.done * max(0, self.total - self.done)

    def success_rate(self) -> float | None:
        return 100.0 * self.correct / self.scored if self.scored else None

    def advance(self, item: str) -> None:
        """A unit of work without right/wrong finished (a house generated, a frame mapped)."""
        self.episode_done(item, None)

    def _stats(self) -> str:
        sr = self.success_rate()
        parts = []
        if self.show_success:
            parts.append(f"success {sr:.1f}%" if sr is not None else "success -")
        if self.errors:
            parts.append(f"errors {self.errors}")
        parts.append(f"elapsed {format_duration(time.monotonic() - self._t0)}")
        parts.append(f"eta {format_duration(self.eta_s())}")
        return ", ".join(parts)

    def status_line(self) -> str:
        line = f"{self.label} {self.done}/{self.total} {self.unit} | {self._stats()}"
        running = _running(self.steps)
        return f"{line} | {running}" if running else line

    def _clear(self) -> None:
        if self.interactive and self._drawn:
            self.stream.write("\r\033[K")

    def _draw(self, force: bool) -> None:
        if self.quiet or not self.interactive:
            return
        now = time.monotonic()
        if not force and now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        self._clear()
        self.stream.write(self.status_line()[:200])
        self.stream.flush()
        self._drawn = True


def _running(steps: Mapping[str, tuple[int, int]]) -> str:
    items = sorted(steps.items())[:3]
    text = " ".join(f"{name} step {s}/{m}" for name, (s, m) in items)
    if len(steps) > 3:
        text += f" +{len(steps) - 3}"
    return text
