"""Job functions for the executor tests: the real run, with one run made to raise or hang.

Workers import this module by name (pytest puts tests/ on sys.path, and Dask's spawned
workers inherit sys.path), so these are real job functions on real workers.
"""

from __future__ import annotations

import time
from typing import Any

from newtonapf.bench.task import RunSpec, run

RAISES = "s000001-v0-g0"
"""The run that raises."""

HANGS = "s000001-v1-g0"
"""The run that hangs, ignoring its own time limit (as a hang inside compiled code would)."""


def raising(spec: RunSpec) -> dict[str, Any]:
    """The real run, except that :data:`RAISES` raises."""
    if spec.id == RAISES:
        raise RuntimeError("injected failure")
    return run(spec)


def hanging(spec: RunSpec) -> dict[str, Any]:
    """The real run, except that :data:`HANGS` sleeps forever."""
    if spec.id == HANGS:
        while True:
            time.sleep(0.05)
    return run(spec)


def slow(spec: RunSpec) -> dict[str, Any]:
    """The real run, half a second later: long enough to kill a worker in the middle."""
    time.sleep(0.5)
    return run(spec)
