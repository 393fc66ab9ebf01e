"""Shorten a clear path by Newton steps on its length energy, keeping it clear.

The path's interior waypoints minimise the elastic energy
``E = 1/2 sum_i |q_{i+1} - q_i|^2`` (end points fixed). For one waypoint, E is the
quadratic ``|q_i - q_{i-1}|^2 / 2 + |q_{i+1} - q_i|^2 / 2``: gradient
``2 q_i - q_{i-1} - q_{i+1}``, Hessian ``2 I``, so its Newton step moves the waypoint
to the midpoint of its neighbours. The smoothing sweeps the waypoints in order
(block Gauss-Seidel Newton) and backtracks each step, halving it, until both segments
it changes pass the continuous step check: a step is taken only when the new segments
are proved clear.

Each accepted step also shortens the path: ``f(q) = |q - a| + |q - b|`` is convex with
``f(midpoint) = |a - b|``, so any point between ``q_i`` and the midpoint is no longer.
Waypoints made redundant are then dropped, each removal (a shortcut from ``q_{i-1}``
to ``q_{i+1}``) also proved clear by the continuous check.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from newtonapf.planning.path import densify
from newtonapf.planning.validity import ConfigurationChecker

SWEEPS = 3
"""Passes over the waypoints of one smoothing (the first do nearly all the shortening)."""

HALVINGS = 3
"""Times a blocked Newton step is halved before the waypoint is left where it is."""

SETTLED = 1e-3
"""A sweep whose largest waypoint move is below this [rad] ends the smoothing."""


def newton_smooth(
    checker: ConfigurationChecker,
    path: np.ndarray,
    spacing: float,
    stop: Callable[[], bool] | None = None,
) -> np.ndarray:
    """The path shortened by Newton steps on its elastic energy, then its shortcuts.

    Args:
        checker: Validity of motions; every segment of ``path`` must be valid.
        path: (K, nq) a clear path [rad], K >= 2.
        spacing: Waypoints are first added so no joint moves more than this between
            two [rad]: the elastic band's resolution.
        stop: Called between sweeps; True ends the smoothing early (still clear).

    Returns:
        (K', nq) a path with the same end points, no longer, and every segment proved
        clear by the continuous step check.
    """
    q = densify(path, spacing).copy()
    n = q.shape[0]
    for _ in range(SWEEPS):
        if stop is not None and stop():
            break
        largest = 0.0
        for i in range(1, n - 1):
            step = 0.5 * (q[i - 1] + q[i + 1]) - q[i]
            for _ in range(HALVINGS + 1):
                new = q[i] + step
                if checker.motion_is_valid(q[i - 1], new) and checker.motion_is_valid(
                    new, q[i + 1]
                ):
                    largest = max(largest, float(np.max(np.abs(step))))
                    q[i] = new
                    break
                step = 0.5 * step
        if largest < SETTLED:
            break
    return shortcut(checker, q)


def shortcut(checker: ConfigurationChecker, path: np.ndarray) -> np.ndarray:
    """Drop every waypoint whose neighbours are joined by a segment proved clear.

    One pass, in order: waypoint i goes when the segment from the last kept waypoint to
    waypoint i + 1 is valid.
    """
    keep = [path[0]]
    for i in range(1, path.shape[0] - 1):
        if not checker.motion_is_valid(keep[-1], path[i + 1]):
            keep.append(path[i])
    keep.append(path[-1])
    return np.array(keep)


def coarsen(checker: ConfigurationChecker, path: np.ndarray, spacing: float) -> np.ndarray:
    """A clear path of many short segments (a solver's iterates) with fewer waypoints.

    Waypoints are kept about ``spacing`` apart (the largest joint change [rad]); each
    new segment must pass the continuous check, else the rows it would skip are kept.

    Args:
        checker: Validity of motions.
        path: (K, nq) a path whose segments are all clear [rad].
        spacing: Joint change between kept waypoints [rad].

    Returns:
        (K', nq), the same end points, every segment clear.
    """
    if path.shape[0] <= 2:
        return np.array(path)
    keep = [0]
    i = 0
    while i < path.shape[0] - 1:
        j = i + 1
        while j + 1 < path.shape[0] and np.max(np.abs(path[j + 1] - path[i])) <= spacing:
            j += 1
        if j > i + 1 and not checker.motion_is_valid(path[i], path[j]):
            j = i + 1  # the original step, already clear
        keep.append(j)
        i = j
    return path[keep]
