"""The time law along a path: toppra's time-optimal parameterisation, sampled.

toppra (Pham and Pham, "A new approach to time-optimal path parameterization based on
reachability analysis", IEEE T-RO 2018) finds the fastest ``s(t)`` along a path, from
rest to rest, such that every joint keeps ``|qd_j| <= v_j`` and ``|qdd_j| <= a_j`` at
its grid points, with ``sdd`` constant between two grid points. :func:`sample` reads
that law off at a fixed period ``dt``, stretched so the duration is a whole number of
periods; :func:`timed` then measures what was written (the derivatives at the samples
and the finite differences of the sampled positions, which are what a controller
stepping from sample to sample executes) and, when a limit is exceeded anywhere (the
grid enforces them only at its points), stretches the time uniformly until none is:
a stretch by ``k`` divides velocities by ``k`` and accelerations by ``k^2``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from newtonapf.errors import NewtonAPFError
from newtonapf.trajectory.limits import JointLimits
from newtonapf.trajectory.path import BlendedPath

MAX_STRETCHES = 20
"""Uniform stretches :func:`timed` tries before giving up."""


class TrajectoryError(NewtonAPFError):
    """No executable trajectory was found along the path (a bug or an extreme input)."""


@dataclass(frozen=True)
class Samples:
    """A trajectory sampled every ``dt`` from rest to rest.

    Attributes:
        t: (N + 1,) times [s], ``t_k = k dt``.
        q: (N + 1, n) positions [rad].
        qd: (N + 1, n) velocities [rad/s].
        qdd: (N + 1, n) accelerations [rad/s^2].
        stretch: Factor >= 1 by which toppra's time law was slowed: the rounding to a
            whole number of periods, and any stretch :func:`timed` needed.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    stretch: float

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return float(self.t[-1])


@contextmanager
def _quiet(name: str) -> Iterator[None]:
    """No log record of the named logger reaches the terminal while active."""
    log = logging.getLogger(name)
    saved = log.disabled
    log.disabled = True
    try:
        yield
    finally:
        log.disabled = saved


def path_velocity(path: BlendedPath, grid: np.ndarray, limits: JointLimits) -> np.ndarray:
    """The time-optimal path speed ``sd`` [rad/s] at each grid point, by toppra, rest to rest.

    Args:
        path: The path.
        grid: (N + 1,) its grid points (:meth:`BlendedPath.gridpoints`).
        limits: Velocity and acceleration limits.

    Raises:
        TrajectoryError: When toppra finds no parameterisation.
    """
    import toppra  # about 1 s to import (it loads matplotlib): only when timing

    constraints = [
        toppra.constraint.JointVelocityConstraint(limits.velocity),
        toppra.constraint.JointAccelerationConstraint(limits.acceleration),
    ]
    with _quiet("toppra"):
        algo = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid,
                                       solver_wrapper="seidel")
        _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise TrajectoryError(f"toppra found no time law: {algo.problem_data.return_code}")
    return np.maximum(np.asarray(sd, dtype=float), 0.0)


def sample(
    path: BlendedPath, grid: np.ndarray, sd: np.ndarray, dt: float, stretch: float = 1.0
) -> Samples:
    """The time law ``(grid, sd)`` sampled every ``dt``, slowed by at least ``stretch``.

    Between grid points ``s_i`` and ``s_i+1`` the path acceleration is constant,
    ``sdd_i = (sd_i+1^2 - sd_i^2) / (2 (s_i+1 - s_i))``, which fixes ``s(t)``. Time is
    stretched by ``k >= stretch`` so that the duration ``k T`` is a whole number of
    periods; then ``qd = q'(s) sd / k`` and ``qdd = (q''(s) sd^2 + q'(s) sdd) / k^2``.

    Args:
        path: The path.
        grid: (N + 1,) grid points [rad].
        sd: (N + 1,) path speeds there [rad/s], 0 at both ends.
        dt: Sample period [s].
        stretch: Least slow-down factor, >= 1.
    """
    ds = np.diff(grid)
    x = sd * sd
    sdd = (x[1:] - x[:-1]) / (2.0 * ds)
    mean = sd[:-1] + sd[1:]
    with np.errstate(divide="ignore"):
        span = np.where(mean > 0, 2.0 * ds / mean, np.inf)
    if not np.all(np.isfinite(span)):
        raise TrajectoryError("the time law stops inside the path")
    tg = np.concatenate([[0.0], np.cumsum(span)])
    total = float(tg[-1])
    periods = max(1, math.ceil(total * stretch / dt * (1.0 - 1e-12)))
    k = periods * dt / total
    t = np.arange(periods + 1) * dt
    tau = t / k
    tau[-1] = total
    i = np.clip(np.searchsorted(tg, tau, side="right") - 1, 0, ds.size - 1)
    h = tau - tg[i]
    s = np.clip(grid[i] + sd[i] * h + 0.5 * sdd[i] * h * h, grid[i], grid[i + 1])
    s[-1] = grid[-1]
    speed = np.maximum(sd[i] + sdd[i] * h, 0.0)
    d1, d2 = path(s, 1), path(s, 2)
    q = path(s, 0)
    q[0], q[-1] = path.vertices[0], path.vertices[-1]
    qd = d1 * (speed / k)[:, None]
    qdd = (d2 * (speed * speed)[:, None] + d1 * sdd[i][:, None]) / (k * k)
    qd[0] = qd[-1] = 0.0
    return Samples(t, q, qd, qdd, k)


def limit_ratio(s: Samples, limits: JointLimits) -> float:
    """How far the samples go past the limits: ``max(velocity ratio, sqrt(accel ratio))``.

    Both the derivatives written at the samples and the finite differences of the
    positions count: ``(q_k+1 - q_k) / dt`` against the velocity limits and
    ``(q_k+1 - 2 q_k + q_k-1) / dt^2`` against the acceleration limits. A value <= 1
    means every one is within its limit; stretching time by the value brings it to 1.
    """
    dt = float(s.t[1] - s.t[0]) if s.t.size > 1 else 1.0
    v = [np.abs(s.qd) / limits.velocity]
    a = [np.abs(s.qdd) / limits.acceleration]
    if s.q.shape[0] > 1:
        dq = np.diff(s.q, axis=0)
        v.append(np.abs(dq) / (dt * limits.velocity))
        a.append(np.abs(np.diff(dq, axis=0)) / (dt * dt * limits.acceleration))
    worst_v = max(float(np.max(x)) if x.size else 0.0 for x in v)
    worst_a = max(float(np.max(x)) if x.size else 0.0 for x in a)
    return max(worst_v, math.sqrt(worst_a))


def timed(path: BlendedPath, limits: JointLimits, dt: float, intervals: int = 1000) -> Samples:
    """The fastest sampled trajectory along ``path`` that keeps the limits everywhere.

    Args:
        path: The path.
        limits: Velocity and acceleration limits.
        dt: Sample period [s].
        intervals: Grid resolution of toppra (see :meth:`BlendedPath.gridpoints`).

    Raises:
        TrajectoryError: When toppra fails, or no stretch brings the samples within the
            limits.
    """
    grid = path.gridpoints(intervals)
    sd = path_velocity(path, grid, limits)
    stretch = 1.0
    for _ in range(MAX_STRETCHES):
        s = sample(path, grid, sd, dt, stretch)
        ratio = limit_ratio(s, limits)
        if ratio <= 1.0:
            return s
        stretch = s.stretch * ratio * (1.0 + 1e-9)
    raise TrajectoryError(f"the samples stay {ratio:.3g} times past the limits")
