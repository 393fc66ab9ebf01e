"""What a timed trajectory is held to: the continuous check, and its distance to the path.

A controller that steps from one sample to the next executes the straight joint
segments between consecutive samples. :func:`first_unsafe_segment` proves each of them
clear with the planner's own continuous check (:func:`newtonapf.solver.safety.step_is_safe`:
conservative advancement, so a link cannot jump over a thin obstacle between two
samples), and :func:`path_deviation` measures how far the samples are from the
verified polyline.
"""

from __future__ import annotations

import numpy as np

from newtonapf.geometry.segments import project_points_on_segments
from newtonapf.problem import Problem

# The bound test of the step check itself, not a second copy of it.
from newtonapf.solver.safety import _time_to_contact, step_is_safe


def _joints_ok(problem: Problem, q: np.ndarray, joint_rho0: float | None) -> np.ndarray:
    """(N + 1,) whether each sample keeps every joint inside its limits (and the pole)."""
    robot = problem.robot
    if not robot.has_limits:
        return np.ones(q.shape[0], dtype=bool)
    margin = np.minimum(q - robot.lower, robot.upper - q).min(axis=1)
    return margin > joint_rho0 if joint_rho0 is not None else margin >= 0.0


def first_unsafe_segment(problem: Problem, q: np.ndarray) -> int | None:
    """The first segment ``q[k] -> q[k + 1]`` that the continuous check cannot prove.

    Each segment is proven the way :func:`~newtonapf.solver.safety.step_is_safe` proves a
    step, carried over consecutive segments so that a trajectory sampled every
    millisecond is not measured at every sample. Link i moves at most ``b_i =
    robot.motion_bound(dq)`` along a straight segment ``dq`` from any configuration, and
    a distance is 1-Lipschitz in the points, so after segments ``k .. m`` no pair can
    have lost more than the sum of their bounds (``b_a + b_b`` for a self pair). While
    that sum stays below every pair's clearance measured at ``q[k]``, the segments are
    clear; where it would not, the clearance is measured again at the segment's start,
    and a segment the sum cannot prove even from there goes to ``step_is_safe`` itself
    (conservative advancement along it). Joint limits bound a box, which holds the
    segment between two samples that it holds.

    Args:
        problem: The problem whose obstacles, self pairs and joint limits count.
        q: (N + 1, nq) samples [rad].

    Returns:
        Its index k (-1 when ``q[0]`` itself is not safe), or None when every segment
        is proven clear.
    """
    ev = problem.evaluate(q[0], value=False)
    if not ev.clearance.safe:
        return -1
    bad_joint = np.flatnonzero(~_joints_ok(problem, q, ev.clearance.joint_rho0))
    last = q.shape[0] - 1 if not bad_joint.size else int(bad_joint[0]) - 1
    robot, pairs = problem.robot, problem.world.pairs
    measured_at, travelled = 0, np.zeros(robot.n_links)
    m = 0
    while m < last:
        dq = q[m + 1] - q[m]
        reach = travelled + robot.motion_bound(dq)
        if _time_to_contact(ev.clearance, reach, pairs) > 1.0:
            travelled, m = reach, m + 1
            continue
        if m > measured_at:
            ev = problem.evaluate(q[m], value=False)
            if not ev.clearance.safe:  # cannot happen: the segments before proved it
                return m - 1
            measured_at, travelled = m, np.zeros(robot.n_links)
            continue
        ok, end, _ = step_is_safe(problem, ev, dq)
        if not ok or end is None:
            return m
        ev, measured_at, travelled, m = end, m + 1, np.zeros(robot.n_links), m + 1
    return None if last == q.shape[0] - 1 else last


def path_deviation(points: np.ndarray, path: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Distance of each point to the polyline through ``path`` [rad], Euclidean.

    Args:
        points: (M, n) joint positions [rad].
        path: (K, n) polyline vertices [rad], K >= 1.
        chunk: Points measured at once (memory: ``chunk * K * n`` floats).

    Returns:
        (M,) the distance of each point to the nearest point of the polyline.
    """
    path = np.asarray(path, dtype=float)
    if path.shape[0] == 1:
        return np.linalg.norm(points - path[0], axis=1)
    a, b = path[:-1], path[1:]
    out = np.empty(points.shape[0])
    for lo in range(0, points.shape[0], chunk):
        c = points[lo : lo + chunk]
        t, ab, _, _ = project_points_on_segments(a, b, c)  # (K - 1, m)
        near = a[:, None, :] + t[:, :, None] * ab[:, None, :]
        out[lo : lo + chunk] = np.linalg.norm(near - c[None, :, :], axis=2).min(axis=0)
    return out
