"""A run's headline numbers as a JSON-able table, and its trajectory as CSV."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from typing import Any

import numpy as np

from newtonapf.fields.orientation import OrientationAttraction
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.problem import Problem
from newtonapf.solver.run import PlanResult, SolverSettings, default_damping


def _finite(x: float) -> float | None:
    """A float, or None for inf/NaN (JSON has neither)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _min(a: np.ndarray) -> float:
    """Minimum of an array, inf when it is empty."""
    return float(np.min(a)) if np.size(a) else math.inf


def sign_flips(x: np.ndarray, eps: float = 1e-12) -> int:
    """How often the increment of ``x`` reverses direction: the zig-zag of Figs. 5-6.

    Args:
        x: (T + 1,) a recorded coordinate along a run, e.g. joint 1 [rad].
        eps: Increments with ``|dx| <= eps`` count as no move and are skipped, so a
            reversal across a pause still counts once.

    Returns:
        The number of consecutive moving increments with opposite signs.
    """
    dx = np.diff(np.asarray(x, dtype=float))
    s = np.sign(dx[np.abs(dx) > eps])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def summarize(result: PlanResult, problem: Problem, settings: SolverSettings) -> dict[str, Any]:
    """The run's outcome, safety margins, cost and the parameters used.

    Clearances are ``rho - rho0``: how far the run stayed outside the forbidden zones.

    Args:
        result: The run.
        problem: The problem it solved.
        settings: The settings it was solved with.

    Returns:
        A table of plain Python values that :func:`json.dumps` accepts with
        ``allow_nan=False``: an infinite or undefined value is None.

        - ``converged``, ``reason``, ``iterations``, ``goal_iteration`` (-1: never),
          ``settle_iterations`` (None unless the run settled).
        - ``final_error`` [m]: ``|x_ef - x_goal|`` at the end.
        - ``final_orientation_error`` [rad]: angle between the goal frame and its goal
          orientation at the end; None without an orientation goal.
        - ``min_clearance`` [m]: over the run, of every link/obstacle pair and every
          self-collision pair (each against its own rho0).
        - ``min_clearance_last_link`` [m]: over the run, of the last link to any obstacle
          (the paper's Table 2).
        - ``joint_limit_margin`` [rad]: over the run, the smallest distance of any joint
          to its nearer hard limit; None without limits.
        - ``safety_cuts``: step halvings forced by the continuous collision check.
        - ``joint1_sign_flips``: reversals of joint 1's motion, an oscillation count.
        - ``seconds_per_iteration`` [s].
        - ``parameters``: method, step, alpha [rad], max_step [rad], tolerance [m],
          k_att [J/m^2], k_rep [J m], rho0 [m], rho1 [m], repulsion, hessian, damping,
          and with an orientation goal k_ori [J/rad^2] and orientation_tolerance [rad]
          (None without).
    """
    min_clearance = min(_min(result.clearance_links), _min(result.clearance_self))
    obstacle_field = next((f for f in problem.fields if isinstance(f, ObstacleRepulsion)), None)
    barrier = obstacle_field.barrier if obstacle_field is not None else None
    damping = settings.damping or default_damping(settings.step)
    settle = result.settle_iterations
    orientation = next(
        (f for f in problem.goal_fields if isinstance(f, OrientationAttraction)), None
    )
    final_angle = (
        _finite(result.orientation_error[-1])
        if orientation is not None and result.orientation_error.size
        else None
    )
    return {
        "converged": bool(result.converged),
        "reason": result.reason,
        "iterations": int(result.iterations),
        "final_error": _finite(result.final_error),
        "final_orientation_error": final_angle,
        "min_clearance": _finite(min_clearance),
        "min_clearance_last_link": _finite(_min(result.clearance_last_link)),
        "joint_limit_margin": _finite(_min(result.joint_margin)),
        "safety_cuts": int(result.safety_cuts),
        "goal_iteration": int(result.goal_iteration),
        "settle_iterations": None if settle < 0 else int(settle),
        "joint1_sign_flips": sign_flips(result.q[:, 0]),
        "seconds_per_iteration": _finite(result.seconds_per_iteration),
        "parameters": {
            "method": settings.method,
            "step": settings.step,
            "alpha": settings.alpha,
            "max_step": settings.max_step,
            "tolerance": settings.tolerance,
            "k_att": problem.attraction.k_att,
            "k_rep": barrier.gain if barrier is not None else None,
            "rho0": problem.rho0,
            "rho1": barrier.rho1 if barrier is not None else None,
            "repulsion": barrier.profile if barrier is not None else None,
            "hessian": "full" if problem.full_hessian else "paper",
            "damping": dataclasses.asdict(damping),
            "k_ori": orientation.k_ori if orientation is not None else None,
            "orientation_tolerance": (
                settings.orientation_tolerance if orientation is not None else None
            ),
        },
    }


def write_trajectory_csv(path: str | os.PathLike[str], result: PlanResult) -> None:
    """Write every iterate: header ``iteration,q1,...,qN``, row 0 is the start.

    Angles [rad] are written with ``repr``, which reads back to the same float.
    """
    nq = result.q.shape[1]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["iteration", *(f"q{i + 1}" for i in range(nq))])
        for i, q in enumerate(result.q):
            w.writerow([i, *(repr(float(v)) for v in q)])
