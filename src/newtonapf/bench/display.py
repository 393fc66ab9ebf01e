"""A sweep's progress on stderr: runs done, how they ended, and the time left.

On a terminal it is a live rich bar; elsewhere (``--progress`` into a log) plain lines,
at most one per ``interval`` seconds, and a last one when the sweep ends.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import IO, Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from newtonapf.bench.report import OUTCOMES, outcome


class SweepProgress:
    """Counts finished rows; pass :meth:`rows` as ``run_suite``'s ``on_rows``.

    Args:
        enabled: Show anything at all.
        label: The suite's name.
        stream: Where to write; ``sys.stderr`` when None.
        interval: Smallest time between two plain lines off a terminal [s].
    """

    def __init__(self, enabled: bool, label: str, stream: IO[str] | None = None,
                 interval: float = 5.0) -> None:
        self.enabled, self.label, self.interval = enabled, label, interval
        self.console = Console(file=stream or sys.stderr, highlight=False)
        self.total = self.done = 0
        self.counts = dict.fromkeys(OUTCOMES, 0)
        """Finished runs per outcome: reached, missed, failed (see :func:`outcome`)."""
        self._bar: Progress | None = None
        self._task: Any = None
        self._t0 = time.monotonic()
        self._last = -float("inf")

    def start(self, total: int) -> None:
        """Begin counting ``total`` runs."""
        self.total, self._t0 = total, time.monotonic()
        if self.enabled and self.console.is_terminal and total:
            self._bar = Progress(
                TextColumn(self.label), BarColumn(bar_width=30), MofNCompleteColumn(),
                TextColumn("reached {task.fields[reached]}, missed {task.fields[missed]}, "
                           "failed {task.fields[failed]}"), TimeElapsedColumn(),
                TextColumn("ETA"), TimeRemainingColumn(), console=self.console,
                transient=True,
            )
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=total, **self.counts)

    def rows(self, rows: list[dict[str, Any]]) -> None:
        """Count a batch of finished rows."""
        self.done += len(rows)
        for r in rows:
            self.counts[outcome(r)] += 1
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, **self.counts)
        elif self.enabled and time.monotonic() - self._last >= self.interval:
            self._last = time.monotonic()
            self.line(self.status())

    @property
    def failed(self) -> int:
        """Runs that failed (a status other than ``ok``)."""
        return self.counts["failed"]

    def status(self) -> str:
        """``runs 120/3000 (reached 80, missed 38, failed 2), 35 s, ETA 14 min``."""
        elapsed = time.monotonic() - self._t0
        left = (elapsed / self.done * (self.total - self.done)) if self.done else float("nan")
        eta = f"{left / 60:.1f} min" if left == left else "-"
        c = self.counts
        return (f"{self.label}: runs {self.done}/{self.total} (reached {c['reached']}, "
                f"missed {c['missed']}, failed {c['failed']}), {elapsed:.0f} s, ETA {eta}")

    def line(self, text: str) -> None:
        """One line of text, above the bar."""
        if self.enabled:
            self.console.print(text, markup=False, highlight=False, soft_wrap=True)

    def __enter__(self) -> SweepProgress:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
        if self.enabled and self.total and exc is None:
            self.line(self.status())
