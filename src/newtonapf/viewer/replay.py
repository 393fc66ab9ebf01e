"""Replay: a ``plan`` or ``simulate`` CSV scrubbed with a slider, played in real time.

A ``simulate`` CSV (``t,q1..qN``) and a timed ``plan`` CSV
(``t,q1..qN,qd1..qdN,qdd1..qddN``) play in their own time; a ``plan --timing none`` CSV
(``iteration,q1..qN``, or bare ``q1..qN``) has no time and plays at ``fps`` rows per
second.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from newtonapf.errors import InputError


@dataclass(frozen=True)
class Trajectory:
    """Rows of a trajectory file.

    Attributes:
        q: (K, nq) configurations [rad].
        t: (K,) times [s] of a ``simulate`` file; None for a ``plan`` file.
        source: The file.
    """

    q: np.ndarray
    t: np.ndarray | None
    source: str

    def times(self, fps: float) -> np.ndarray:
        """(K,) when each row shows [s]: the file's times, else ``row / fps``."""
        if self.t is not None:
            return self.t - self.t[0]
        return np.arange(self.q.shape[0]) / fps


def read_trajectory(path: str | os.PathLike[str], nq: int) -> Trajectory:
    """Read a ``plan --out`` or ``simulate --out`` CSV.

    Args:
        path: The CSV file.
        nq: The scene robot's joint count, which the file must match.

    Raises:
        InputError: ``--trajectory`` on a missing file, a header that is neither, a
            joint count that is not the robot's, or a value that is not a finite number.
    """
    key = "--trajectory"
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r]
    except FileNotFoundError:
        raise InputError(key, f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(key, f"{path}: cannot read ({exc})") from None
    if not rows:
        raise InputError(key, f"{path}: empty file")
    head = [h.strip() for h in rows[0]]
    joints = [f"q{i + 1}" for i in range(nq)]
    derivatives = [f"{p}{i + 1}" for p in ("qd", "qdd") for i in range(nq)]
    first = 1
    if head[1:] == joints and head[0] in ("t", "iteration"):
        timed, body = head[0] == "t", rows[1:]
    elif head == ["t", *joints, *derivatives]:  # a timed plan: its positions
        timed, body = True, rows[1:]
    elif head == joints:
        timed, body, first = False, rows[1:], 0
    else:
        raise InputError(
            key, f"{path}: header must be t,q1..q{nq} (simulate), t,q1..q{nq},qd1..,qdd1.. "
            f"(plan) or iteration,q1..q{nq} (plan --timing none), "
            f"got {','.join(head[:4])}{'...' if len(head) > 4 else ''}",
        )
    try:
        data = np.array([[float(x) for x in r] for r in body], dtype=float)
    except ValueError as exc:
        raise InputError(key, f"{path}: {exc}") from None
    width = len(head)
    if data.size == 0 or data.ndim != 2 or data.shape[1] != width:
        raise InputError(key, f"{path}: needs at least one row of {width} numbers")
    if not np.all(np.isfinite(data)):
        raise InputError(key, f"{path}: every value must be a finite number")
    q = data[:, first : first + nq]
    t = data[:, 0] if timed else None
    if t is not None and np.any(np.diff(t) < 0):
        raise InputError(key, f"{path}: times must not decrease")
    return Trajectory(q, t, str(path))
