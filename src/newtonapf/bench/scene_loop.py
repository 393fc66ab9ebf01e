"""A suite's drawn scenes through a script's own job: serially or in worker processes.

For the scripts that run something other than a suite's variants over its scenes (the
escape oracle, NEO beside the controller: ``benchmarks/escape_oracle.py``,
``benchmarks/compare_neo.py``), the loop they share: draw the suite's first scenes
(:func:`drawn_scenes`), map a job function over their jobs in order, in this process or
in a process pool (:func:`map_jobs`), and, to resume an interrupted run, keep each
finished row as a JSON line (:class:`RowLog`). ``newtonapf bench`` itself has its own
journal (:mod:`newtonapf.bench.journal`), keyed on the suite's fingerprint.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from newtonapf.bench.draw import DrawnScene, draw_scene
from newtonapf.bench.suite import Suite, load_suite


def drawn_scenes(path: str | Path, limit: int | None = None) -> tuple[Suite, list[DrawnScene]]:
    """A suite file and its first ``limit`` scenes (all of them for None), drawn."""
    suite = load_suite(path)
    n = suite.count if limit is None else min(limit, suite.count)
    return suite, [draw_scene(suite.family, suite.params, suite.seed, i) for i in range(n)]


def map_jobs(fn: Callable[[Any], dict[str, Any]], jobs: Iterable[Any],
             workers: int = 1) -> Iterator[dict[str, Any]]:
    """``fn`` of each job, in the jobs' order, as each finishes.

    Args:
        fn: A module-level function (picklable, for ``workers > 1``).
        jobs: Its arguments, one per call (picklable, for ``workers > 1``).
        workers: 1 to run in this process; more for a process pool of that size.
    """
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as ex:
            yield from ex.map(fn, jobs)
    else:
        for job in jobs:
            yield fn(job)


class RowLog:
    """Finished rows, one JSON line each, read back on the next run to resume.

    Args:
        path: The ``.jsonl`` file (its folder is made when missing); rows already in it
            are :attr:`rows`, keyed by their ``id`` (a later line replaces an earlier).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.rows: dict[str, dict[str, Any]] = {}
        if self.path.is_file():
            for line in self.path.read_text().splitlines():
                if line.strip():
                    row = json.loads(line)
                    self.rows[row["id"]] = row
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def append(self, row: dict[str, Any]) -> None:
        """Keep one finished row (written and flushed at once)."""
        with self.path.open("a") as f:
            f.write(json.dumps(row) + "\n")
        self.rows[row["id"]] = row
