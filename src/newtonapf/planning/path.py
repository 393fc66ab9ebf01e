"""Joint-space paths: straight segments between waypoints, their length and their check.

A path is an array (K, nq) of waypoints [rad]; the robot moves along the straight
joint segment between consecutive ones. That is what the continuous step check proves
clear, and what every path the planner returns is made of.
"""

from __future__ import annotations

import numpy as np

from newtonapf.problem import Problem
from newtonapf.solver.safety import step_is_safe


def path_length(path: np.ndarray) -> float:
    """Joint-space length ``sum |q_{i+1} - q_i|`` of a path (K, nq) [rad]."""
    path = np.asarray(path, dtype=float)
    if path.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """The same path with waypoints added so no joint moves more than ``max_step`` [rad].

    Each segment is split into equal parts along itself: the path does not change, only
    its rows (as a solver's iterates are at most one capped step apart).

    Args:
        path: (K, nq) waypoints [rad], K >= 1.
        max_step: Largest change of any joint between two rows [rad], > 0.

    Returns:
        (K', nq) with K' >= K; the original waypoints are rows of it.
    """
    path = np.asarray(path, dtype=float)
    rows = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        parts = max(1, int(np.ceil(float(np.max(np.abs(b - a), initial=0.0)) / max_step)))
        t = np.arange(1, parts + 1)[:, None] / parts
        seg = a + t * (b - a)
        seg[-1] = b  # exactly the waypoint, not a rounded copy
        rows.append(seg)
    return np.concatenate(rows)


def first_unsafe_segment(problem: Problem, path: np.ndarray, max_evals: int = 256) -> int | None:
    """Check every segment of a path with the continuous step check, from scratch.

    Args:
        problem: The problem.
        path: (K, nq) waypoints [rad].
        max_evals: Distance queries one segment's check may make.

    Returns:
        The index i of the first segment ``path[i] -> path[i + 1]`` not proved clear
        (or -1 when the first waypoint itself is not clear); None when the whole path is.
    """
    path = np.asarray(path, dtype=float)
    ev = problem.evaluate(path[0], value=False)
    if not ev.clearance.safe:
        return -1
    for i in range(path.shape[0] - 1):
        dq = path[i + 1] - path[i]
        if not np.any(dq):
            continue
        safe, end, _ = step_is_safe(problem, ev, dq, max_evals)
        if not safe or end is None:
            return i
        # The next segment starts exactly at the next waypoint (q + dq may differ from
        # it in the last bit).
        ev = problem.evaluate(path[i + 1], value=False)
        if not ev.clearance.safe:
            return i
    return None
