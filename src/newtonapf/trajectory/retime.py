"""A plan's verified path as an executable trajectory: timed, sampled, and checked.

:func:`time_parameterize` rounds the corners of the verified path within
``tolerance`` (:mod:`newtonapf.trajectory.path`), times it with toppra under the joint
velocity and acceleration limits and samples it every ``dt``
(:mod:`newtonapf.trajectory.timing`), then proves every straight segment between
consecutive samples clear with the continuous check (:mod:`newtonapf.trajectory.verify`).
When a segment cannot be proven (the rounded corners pass closer to an obstacle than
the verified path does), it tries again with a tolerance ten times smaller, up to
:data:`ATTEMPTS` times: as the tolerance shrinks the trajectory tends to the verified
path itself, stopping at its corners.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from newtonapf.errors import InputError
from newtonapf.problem import Problem
from newtonapf.trajectory.limits import JointLimits, resolve_limits
from newtonapf.trajectory.path import blended_path
from newtonapf.trajectory.timing import TrajectoryError, timed
from newtonapf.trajectory.verify import first_unsafe_segment, path_deviation

if TYPE_CHECKING:
    from newtonapf.scene.build import Scene

PATH_TOLERANCE = 1e-3
"""Default largest distance [rad] of a timed trajectory from the verified path
(Euclidean, in joint space)."""

ATTEMPTS = 4
"""Tolerances tried, each ten times smaller than the one before."""


@dataclass(frozen=True)
class Trajectory:
    """Joint positions, velocities and accelerations every ``dt``, from rest to rest.

    Attributes:
        t: (N + 1,) times [s], ``t_k = k dt``.
        q: (N + 1, nq) positions [rad]; ``q[0]`` is the start and ``q[-1]`` the last
            iterate of the plan, exactly.
        qd: (N + 1, nq) velocities [rad/s]; 0 at both ends.
        qdd: (N + 1, nq) accelerations [rad/s^2].
        dt: Sample period [s].
        tolerance: The bound on the distance to the verified path it was built with [rad].
        deviation: The largest distance of a sample to the verified path, measured [rad].
        stretch: Factor >= 1 by which toppra's time-optimal law was slowed (rounding the
            duration to whole periods, and any fix of limits exceeded between grid points).
        limits: The limits it keeps.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    dt: float
    tolerance: float
    deviation: float
    stretch: float
    limits: JointLimits

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return float(self.t[-1])


def _at_rest(q: np.ndarray, dt: float, tolerance: float, limits: JointLimits) -> Trajectory:
    z = np.zeros((1, q.shape[0]))
    return Trajectory(np.zeros(1), q[None, :].copy(), z, z.copy(), dt, tolerance, 0.0, 1.0,
                      limits)


def time_parameterize(
    problem: Problem,
    q: np.ndarray,
    limits: JointLimits,
    dt: float,
    tolerance: float = PATH_TOLERANCE,
) -> Trajectory:
    """The time-optimal trajectory along the verified path through ``q``, sampled.

    Guarantees of the result: every sample is within ``tolerance`` of the polyline
    through ``q`` [rad]; every velocity and acceleration written, and every finite
    difference of the positions (``(q_k+1 - q_k) / dt``, ``(q_k+1 - 2 q_k + q_k-1) /
    dt^2``), is within ``limits``; and every straight joint segment between consecutive
    samples is proven clear by the continuous check.

    Args:
        problem: The problem the path was planned in.
        q: (K, nq) the plan's iterates [rad] (``PlanResult.q``), each step between two
            of them proven clear by the planner.
        limits: Joint velocity and acceleration limits.
        dt: Sample period [s], > 0.
        tolerance: Largest distance to the verified path [rad], > 0 (the first one
            tried; see :data:`ATTEMPTS`). Larger is faster: the corners are rounded
            wider (docs/trajectories.md has figures).

    Raises:
        InputError: On a ``dt`` or ``tolerance`` out of range, or iterates that do not
            fit the robot.
        TrajectoryError: When toppra fails, or no tolerance tried gives segments the
            continuous check proves.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise InputError("dt", f"must be a finite number > 0 [s], got {dt}")
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise InputError("tolerance", f"must be a finite number > 0 [rad], got {tolerance}")
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != problem.nq:
        raise InputError("q", f"must be (K, {problem.nq}) iterates, got shape {q.shape}")
    tol = float(tolerance)
    for _ in range(ATTEMPTS):
        path = blended_path(q, tol)
        if path is None:
            return _at_rest(q[0], float(dt), tol, limits)
        s = timed(path, limits, float(dt))
        deviation = float(np.max(path_deviation(s.q, q)))
        if deviation > tol + 1e-12:  # the blends' bound (path.py) is broken: a bug
            raise TrajectoryError(f"samples {deviation:.3g} rad from the path, over {tol:g}")
        if first_unsafe_segment(problem, s.q) is None:
            return Trajectory(s.t, s.q, s.qd, s.qdd, float(dt), tol, deviation, s.stretch,
                              limits)
        tol /= 10.0
    raise TrajectoryError(
        f"no timed trajectory within {tol * 10:g} to {tolerance:g} rad of the verified path "
        "passed the continuous check; the iterates themselves (plan --timing none) are proven"
    )


def scene_trajectory(scene: Scene, q: np.ndarray, tolerance: float = PATH_TOLERANCE) -> Trajectory:
    """:func:`time_parameterize` with a scene's limits, sampled at its control rate.

    The limits are the robot's own (:func:`~newtonapf.trajectory.limits.default_limits`)
    or the scene's ``control.max_joint_velocity`` and ``control.max_joint_acceleration``;
    the period is ``1 / control.rate`` (1 ms by default), the controller's tick.

    Args:
        scene: The scene that was planned.
        q: (K, nq) the plan's iterates [rad].
        tolerance: See :func:`time_parameterize`.
    """
    c = scene.control
    limits = resolve_limits(scene.problem.robot, c.max_joint_velocity, c.max_joint_acceleration)
    return time_parameterize(scene.problem, q, limits, 1.0 / c.rate, tolerance)
