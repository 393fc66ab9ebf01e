"""Continuous collision checking of a joint step by conservative advancement.

Checking only the end point of a step can miss a link that jumps over a thin obstacle.
Along ``q + t dq``, every point of link i moves at most ``t * b_i`` where
``b = robot.motion_bound(dq)``, and a surface distance is 1-Lipschitz in the points that
define it, so a pair with clearance c cannot reach its forbidden zone before
``t + c / b`` (``c / (b_a + b_b)`` for a self pair), where b bounds each link's speed
along the path. Advancing by that amount and re-measuring proves a step safe, or finds
how far it is safe.

With the compiled path (:mod:`newtonapf.kernels`) the advancement runs in one kernel
call, the same algorithm on the same distances; the evaluation at the end point, which
is the next iterate's, is the problem's own.
"""

from __future__ import annotations

import numpy as np

from newtonapf.problem import Clearance, Evaluation, Problem


def _self_time_to_contact(c: Clearance, bound: np.ndarray, pairs: np.ndarray) -> float:
    """Smallest step fraction after which some self pair could reach its forbidden zone."""
    if not c.self_pairs.size:
        return np.inf
    rel = bound[pairs[:, 0]] + bound[pairs[:, 1]]
    m = rel > 0
    return float(np.min(c.self_pairs[m] / rel[m])) if m.any() else np.inf


def _time_to_contact(c: Clearance, bound: np.ndarray, pairs: np.ndarray) -> float:
    """Smallest step fraction after which some pair could reach its forbidden zone."""
    tau = np.inf
    links = c.links
    moving = bound > 0
    if links.size and moving.any():
        tau = min(tau, float(np.min(links[moving] / bound[moving])))
    return min(tau, _self_time_to_contact(c, bound, pairs))


def joint_fraction(lower: np.ndarray, upper: np.ndarray, q: np.ndarray, dq: np.ndarray) -> float:
    """Largest ``t`` in [0, 1] keeping ``q + t dq`` inside the joint limits (exact)."""
    t = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(dq > 0, (upper - q) / dq, np.inf)
        lo = np.where(dq < 0, (lower - q) / dq, np.inf)
    t = min(t, float(np.min(up)), float(np.min(lo)))
    return max(t, 0.0)


def step_is_safe(
    problem: Problem,
    start: Evaluation,
    dq: np.ndarray,
    max_evals: int = 64,
    duration: float | None = None,
) -> tuple[bool, Evaluation | None, int]:
    """Whether the straight joint path from ``start.state.q`` over ``dq`` stays clear.

    Args:
        problem: The problem, for its robot and distance queries.
        start: Evaluation at the start of the step (must be safe).
        dq: (nq,) the step [rad].
        max_evals: Give up (report unsafe) after this many distance queries.
        duration: Wall time the step takes [s] (a control tick). With it, the obstacles
            move by their velocities (``World.obstacle_velocities``) over the step, and
            the check accounts for it (see :func:`moving_step_is_safe`).

    Returns:
        safe: True when every pair keeps ``rho > rho0`` along the whole path and every
            joint stays inside its limits.
        end: Evaluation at the end of the step when safe, else None (with ``duration``,
            measured with the obstacles where they are at the step's end).
        evals: Distance queries made.
    """
    if duration is not None and np.any(problem.world.obstacle_velocities):
        return moving_step_is_safe(problem, start, dq, duration, max_evals)
    q0 = start.state.q
    kernel = getattr(problem, "_kernel", None)
    if kernel is not None and hasattr(kernel, "step_clear"):
        clear, evals = kernel.step_clear(start, dq, max_evals)
        if not clear:
            return False, None, evals
        end = problem.evaluate(q0 + dq)
        if not end.clearance.safe:
            return False, None, evals + 1
        return True, end, evals + 1
    robot = problem.robot
    if robot.has_limits and joint_fraction(robot.lower, robot.upper, q0, dq) < 1.0:
        return False, None, 0
    pairs = problem.world.pairs
    t, c, evals = 0.0, start.clearance, 0
    bound = robot.motion_bound(dq)
    if _time_to_contact(c, bound, pairs) < 1.0:
        # The configuration-free bound cannot prove it; use the start state's.
        bound = robot.motion_bound(dq, start.state)
    while True:
        tau = _time_to_contact(c, bound, pairs)
        if t + tau >= 1.0:
            break
        # Within 1e-9 of the step of contact: treat as touching.
        if tau <= 1e-9 or evals >= max_evals:
            return False, None, evals
        t += tau
        mid = problem.evaluate(q0 + t * dq, value=False)
        c = mid.clearance
        evals += 1
        if not c.safe:
            return False, None, evals
        # A speed bound for the rest of the path from where it has got to, per unit of
        # the original t: often much tighter once the arm has moved.
        rest = robot.motion_bound((1.0 - t) * dq, mid.state) / (1.0 - t)
        bound = np.minimum(bound, rest)
    end = problem.evaluate(q0 + dq)
    evals += 1
    if not end.clearance.safe:
        return False, None, evals
    return True, end, evals


def moving_step_is_safe(
    problem: Problem, start: Evaluation, dq: np.ndarray, duration: float, max_evals: int = 64
) -> tuple[bool, Evaluation | None, int]:
    """:func:`step_is_safe` for a step taken while the obstacles move.

    Over the step, obstacle j travels ``s_j = |v_j| * duration``, linearly in the step
    fraction t. A link/obstacle clearance then falls at most at ``b_i + s_j`` per unit t
    (the link's speed bound plus the obstacle's), so the time to contact of that pair is
    ``c_ij / (b_i + s_j)``; self pairs are as before. Intermediate measurements move the
    obstacles to where they are at t, and the world is put back as it was afterwards:
    whoever drives the loop moves it for real.

    Only the configuration-free motion bound is used (it holds from any state), which is
    tight for the short steps of a control tick. When the bound proves the whole tick
    clear at once (the common case), the world is not moved and the end point is
    measured with the obstacles where they stand.
    """
    q0 = start.state.q
    robot, world = problem.robot, problem.world
    if robot.has_limits and joint_fraction(robot.lower, robot.upper, q0, dq) < 1.0:
        return False, None, 0
    p0 = world.obstacle_positions()
    v = world.obstacle_velocities
    travel = np.linalg.norm(v, axis=1) * duration
    pairs = world.pairs
    bound = robot.motion_bound(dq)

    def time_to_contact(c: Clearance) -> float:
        tau = np.inf
        if c.pairs.size:
            rate = bound[:, None] + travel[None, :]
            m = rate > 0
            if m.any():
                tau = float(np.min(c.pairs[m] / rate[m]))
        return min(tau, _self_time_to_contact(c, bound, pairs))

    def at(t: float) -> None:
        world.update(p0 + t * duration * v)  # NaN rows (fixed groups) stay NaN

    t, c, evals = 0.0, start.clearance, 0
    if time_to_contact(c) >= 1.0:
        # The bound proves the whole tick clear of the moving obstacles, its end
        # included: the world need not be moved. The end is measured where it stands.
        end = problem.evaluate(q0 + dq)
        return (True, end, 1) if end.clearance.safe else (False, None, 1)
    try:
        while True:
            tau = time_to_contact(c)
            if t + tau >= 1.0:
                break
            if tau <= 1e-9 or evals >= max_evals:
                return False, None, evals
            t += tau
            at(t)
            c = problem.evaluate(q0 + t * dq, value=False).clearance
            evals += 1
            if not c.safe:
                return False, None, evals
        at(1.0)
        end = problem.evaluate(q0 + dq)
        evals += 1
    finally:
        world.update(p0)
    if not end.clearance.safe:
        return False, None, evals
    return True, end, evals
