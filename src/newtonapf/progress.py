"""A terminal progress reporter: what a running solve is doing, shown on stderr.

On a terminal it is a live rich line (iteration, error, clearance, rate) that redraws in
place. Forced on where stderr is not a terminal (a log file, a pipe) it writes plain
lines instead, at most one per ``interval`` seconds, so a log stays readable.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import IO, Any

from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn


def wants_progress(force: bool, quiet: bool, stream: IO[str] | None = None) -> bool:
    """Whether to show progress: ``quiet`` wins, then ``force``, else only on a terminal.

    Args:
        force: ``--progress`` was given.
        quiet: ``--quiet`` was given.
        stream: Where progress would go; ``sys.stderr`` when None.
    """
    if quiet:
        return False
    if force:
        return True
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _fmt(v: float, unit: str) -> str:
    """A value with its unit, or ``n/a`` for inf/NaN (no pair, no iterate yet)."""
    return f"{v:.4g} {unit}" if v == v and abs(v) != float("inf") else "n/a"


def _rate(seconds_per_iteration: float) -> str:
    """Iterations per second, from the mean time of one [s]."""
    if not seconds_per_iteration > 0:
        return "- it/s"
    rate = 1.0 / seconds_per_iteration
    return f"{rate:.0f} it/s" if rate >= 100 else f"{rate:.3g} it/s"


class TerminalProgress:
    """Shows a solve's :class:`~newtonapf.solver.run.ProgressReport` and text lines on stderr.

    Use it as a context manager around the solve and pass it as ``progress``. When
    ``enabled`` is False every call does nothing, so callers need no branches.

    Args:
        enabled: Show anything at all (see :func:`wants_progress`).
        total: The iteration limit, for the bar; None for no bar.
        label: What is being solved (a scene name), shown first.
        stream: Where to write; ``sys.stderr`` (looked up at each write) when None.
        interval: Smallest time between two plain lines when ``stream`` is not a
            terminal [s].
    """

    def __init__(
        self,
        enabled: bool,
        total: int | None = None,
        label: str = "",
        stream: IO[str] | None = None,
        interval: float = 1.0,
    ) -> None:
        self.enabled = enabled
        self.total = total
        self.label = label
        self.interval = interval
        self._console = Console(file=stream, stderr=stream is None, highlight=False)
        self._live = enabled and self._console.is_terminal
        self._bar: Progress | None = None
        self._task: Any = None
        self._last_line = -float("inf")

    def __enter__(self) -> TerminalProgress:
        if self._live:
            self._bar = Progress(
                SpinnerColumn(),
                TextColumn("{task.description}"),
                BarColumn(bar_width=20),
                TextColumn("it {task.completed:.0f}  error {task.fields[error]}  "
                           "clearance {task.fields[clearance]}  {task.fields[rate]}"),
                TimeElapsedColumn(),
                console=self._console,
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task(
                self.label, total=self.total, error="-", clearance="-", rate="-"
            )
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def __call__(self, report: Any) -> None:
        """Show one progress report of the solve.

        Args:
            report: A :class:`~newtonapf.solver.run.ProgressReport`: ``iteration``,
                ``error`` [m], ``clearance`` [m], ``seconds_per_iteration`` [s],
                ``active_pairs``, ``elapsed`` [s].
        """
        if not self.enabled:
            return
        error, clearance = _fmt(report.error, "m"), _fmt(report.clearance, "m")
        rate = _rate(report.seconds_per_iteration)
        if self._bar is not None:
            self._bar.update(
                self._task, completed=report.iteration, error=error, clearance=clearance,
                rate=rate,
            )
            return
        now = time.monotonic()
        if now - self._last_line < self.interval:
            return
        self._last_line = now
        of = f"/{self.total}" if self.total else ""
        head = f"{self.label}: " if self.label else ""
        self.line(
            f"{head}iteration {report.iteration}{of}  error {error}  clearance {clearance}  "
            f"{rate}  active pairs {report.active_pairs}"
        )

    def line(self, text: str) -> None:
        """Show one line of text (``reproduce`` reports its stages this way)."""
        if self.enabled:
            self._console.print(text, markup=False, highlight=False, soft_wrap=True)
