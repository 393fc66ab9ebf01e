"""A run's headline numbers as a JSON-able table, and its trajectory as CSV."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from newtonapf.assembly import assemble
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.orientation import OrientationAttraction
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion
from newtonapf.problem import Problem
from newtonapf.solver.newton import Damping, newton_step
from newtonapf.solver.run import PlanResult, SolverSettings, default_damping

STALLED = ("stagnation", "blocked")
"""Stop reasons of a run that stalled short of the goal."""

BLOCKING_SHARE = 0.5
"""Share of the attraction's pull one term must cancel to be named the stall's cause."""

SINGULAR_PULL = 1e-6
"""Attraction pull ratio below which the pull is lost in a singular pose (a local minimum)."""


def finite_or_none(x: float) -> float | None:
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


def _tidy(x: float | None) -> float | None:
    """A computed parameter as written, to 12 significant digits.

    Arithmetic on the user's numbers (``0.0025000000000000005``) then reads back as the
    number meant (``0.0025``); a number the user typed is unchanged.
    """
    return None if x is None else float(f"{float(x):.12g}")


@dataclass(frozen=True)
class Closest:
    """The smallest clearance of a run, computed exactly, and where it occurred.

    Attributes:
        clearance: ``rho - rho0`` [m]; inf when the run has no such pair.
        iteration: The iterate where it occurred; -1 with no pair.
        pair: The pair, e.g. ``"link 15/obstacles[4]"`` or ``"panda_link3_0/panda_link5_0"``;
            None with no pair.
    """

    clearance: float
    iteration: int
    pair: str | None


def exact_clearances(problem: Problem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair's exact clearance at one configuration, with no broad-phase bound.

    Args:
        problem: The problem.
        q: (nq,) configuration [rad].

    Returns:
        ``(L, M)`` link/obstacle and ``(P,)`` self-pair clearances ``rho - rho0`` [m].
    """
    prox = problem.world.proximity(problem.robot.state(q), np.inf, np.inf)
    return prox.obstacle_rho - problem.rho0, prox.self_rho - problem.self_rho0


def exact_run_minimum(
    lower: np.ndarray, exact: Callable[[int], tuple[float, str | None]]
) -> Closest:
    """The exact minimum over a run's iterates, from a lower bound at each.

    Iterates are queried exactly in order of increasing bound, until the next bound is
    no lower than the smallest exact value found: no iterate left can hold a smaller
    one. When the bounds are exact where it matters, that is one query.

    Args:
        lower: (T + 1,) a lower bound of the minimum clearance at each iterate [m].
        exact: Iterate -> (its exact minimum [m], the pair that has it).
    """
    best = Closest(math.inf, -1, None)
    for t in np.argsort(lower, kind="stable"):
        if not lower[t] < best.clearance:
            break
        value, pair = exact(int(t))
        if value < best.clearance:
            best = Closest(value, int(t), pair)
    return best


def closest_approach(result: PlanResult, problem: Problem) -> tuple[Closest, Closest]:
    """The run's exact minimum clearance over all pairs, and of the last link.

    The recorded clearances of pairs beyond the broad phase are lower bounds (a
    bounding-sphere bound for self pairs, see :class:`newtonapf.geometry.proximity.World`);
    the minimum is recomputed exactly, with every pair's closest points.

    Returns:
        (over every link/obstacle and self pair, of the last link to any obstacle).
    """
    robot = problem.robot
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def at(t: int) -> tuple[np.ndarray, np.ndarray]:
        if t not in cache:
            cache[t] = exact_clearances(problem, result.q[t])
        return cache[t]

    def every_pair(t: int) -> tuple[float, str | None]:
        obstacle, own = at(t)
        best, pair = math.inf, None
        if obstacle.size:
            li, oi = np.unravel_index(int(np.argmin(obstacle)), obstacle.shape)
            best = float(obstacle[li, oi])
            pair = f"{robot.link_name(li)}/{problem.world.label(int(oi))}"
        if own.size and float(own.min()) < best:
            k = int(np.argmin(own))
            a, b = problem.world.pairs[k]
            best, pair = float(own[k]), f"{robot.link_name(a)}/{robot.link_name(b)}"
        return best, pair

    def last_link(t: int) -> tuple[float, str | None]:
        obstacle = at(t)[0]
        if not obstacle.size:
            return math.inf, None
        li = obstacle.shape[0] - 1
        oi = int(np.argmin(obstacle[li]))
        return float(obstacle[li, oi]), f"{robot.link_name(li)}/{problem.world.label(oi)}"

    n = result.q.shape[0]
    links = result.clearance_links.reshape(n, -1)
    lower = np.minimum(
        links.min(axis=1) if links.shape[1] else np.full(n, np.inf), result.clearance_self
    )
    last = result.clearance_last_link.reshape(n, -1)
    lower_last = last.min(axis=1) if last.shape[1] else np.full(n, np.inf)
    return exact_run_minimum(lower, every_pair), exact_run_minimum(lower_last, last_link)


def stall_cause(result: PlanResult, problem: Problem) -> tuple[str | None, int | None]:
    """Why a run stalled short of the goal: see :func:`summarize`, ``stall_cause``.

    Returns:
        (cause, the blocking obstacle's index or None).
    """
    # A run whose fallback found no path keeps the local run's rows: why it stalled.
    reason = result.local_reason if result.reason == "no_path_found" else result.reason
    if reason not in STALLED:
        return None, None
    # The lowest point reached: the last iterate of a monotone (safeguarded) run, and
    # the iterate nearest the minimum for a fixed step that circles it.
    best = int(np.argmin(result.potential))
    q = result.q[best]
    # The fields' own reference path, term by term (the compiled path gives only sums).
    state = problem.robot.state(q)
    prox = problem.world.proximity(
        state, max(f.reach for f in problem.fields), max(f.self_reach for f in problem.fields)
    )
    nq = problem.nq
    pull = np.zeros(nq)
    pull_bound = 0.0
    sources: dict[tuple[str, int], np.ndarray] = {}
    terms, n_goal = [], 0

    def add(key: tuple[str, int], g: np.ndarray) -> None:
        sources[key] = sources.get(key, np.zeros(nq)) + g

    total = np.zeros(nq)
    for f in problem.fields:
        t = f.terms(state, prox)
        if t is None:
            continue
        terms.append(t)
        per = np.einsum("mkn,mk->mn", t.jac, t.grad)  # each control point's part of g
        total += per.sum(axis=0)
        if any(f is h for h in problem.goal_fields):
            n_goal += 1
            pull += per.sum(axis=0)
            pull_bound += sum(
                float(np.linalg.norm(j, 2) * np.linalg.norm(gr))
                for j, gr in zip(t.jac, t.grad, strict=True)
            )
        elif isinstance(f, ObstacleRepulsion):
            c = prox.obstacle
            obstacle = c.obstacle[c.rho < f.barrier.rho1]
            for k in np.unique(obstacle):
                add(("obstacle", int(k)), per[obstacle == k].sum(axis=0))
        elif isinstance(f, JointLimitRepulsion):
            add(("joint_limit", -1), per.sum(axis=0))
        elif isinstance(f, SelfCollisionRepulsion):
            add(("self_collision", -1), per.sum(axis=0))
    robot = problem.robot
    if robot.has_limits:
        # A joint held at its hard limit: the limit's reaction cancels g on that joint.
        held = ((q <= robot.lower) & (total > 0)) | ((q >= robot.upper) & (total < 0))
        if held.any():
            add(("joint_limit", -1), np.where(held, -total, 0.0))
    if pull_bound == 0.0 or float(np.linalg.norm(pull)) <= SINGULAR_PULL * pull_bound:
        return "local_minimum", None
    if not sources:
        return "step", None
    # The Newton step the pull alone asks for, in the curvature of the whole potential
    # there: it weighs each term by how much it holds back the move towards the goal.
    model = assemble(terms, nq, n_goal=n_goal)
    try:
        toward = newton_step(dataclasses.replace(model, g=pull), Damping()).dq
    except (ArithmeticError, np.linalg.LinAlgError):
        toward = -pull
    if not (np.all(np.isfinite(toward)) and float(pull @ toward) < 0.0):
        toward = -pull
    shares = {key: float(g @ toward) / -float(pull @ toward) for key, g in sources.items()}
    if sum(shares.values()) < BLOCKING_SHARE:
        return "step", None  # the way down is open: the steps, not the potential, stalled
    (kind, index), share = max(shares.items(), key=lambda kv: kv[1])
    if share < BLOCKING_SHARE:
        return "local_minimum", None
    return kind, (index if kind == "obstacle" else None)


def summarize(result: PlanResult, problem: Problem, settings: SolverSettings) -> dict[str, Any]:
    """The run's outcome, safety margins, cost and the parameters used.

    Clearances are ``rho - rho0``: how far the run stayed outside the forbidden zones.
    They are exact: where the run recorded a broad-phase lower bound, the minimum is
    recomputed with every pair's closest points (see :func:`closest_approach`).

    Why a run stalled (``stall_cause``) is read off the local model at the lowest point
    it reached (the iterate of least potential: the last one of a safeguarded run).
    With ``a`` the goal fields' part of g (the attraction's pull) and
    ``d = -(H + lambda I)^-1 a`` the Newton step that the pull alone asks for, in the
    curvature H of the whole potential there (lambda by the default rule of
    :class:`~newtonapf.solver.newton.Damping`, whose damped-least-squares term keeps d
    finite in a nearly singular pose), every repulsive source ``k`` (one
    obstacle; all self pairs; the joint limits, their barrier plus the reaction of
    joints held at a hard limit) gets the share of that move it cancels,
    ``s_k = g_k . d / (-a . d)``; at a stall (g ~ 0) the shares sum to about 1. Then:

    - ``local_minimum`` when the pull itself is lost, ``|a| <= 1e-6 sum |J_i| |grad_i|``
      (a singular pose, e.g. the arm stretched straight away from the goal);
    - ``step`` when the sources together cancel less than half of the move
      (``sum s_k < 0.5``): the way down is open and the steps, not the potential,
      stalled, e.g. a fixed ``paper`` step too long to settle into the tolerance;
    - the source with the largest share when it cancels at least half:
      ``obstacle`` (named in ``stall_obstacle``), ``joint_limit`` or ``self_collision``;
    - else ``local_minimum``: several terms balance the pull together.

    So a local minimum of the potential that mainly one obstacle's repulsion creates is
    reported as ``obstacle``, with the obstacle to move; ``local_minimum`` is left for
    minima that no single term explains. In Test 1 (``paper_test1``, paper step) the end
    effector stalls beside obstacle 5 (``obstacles[4]``), but the obstacle named is
    ``obstacles[7]`` at (0.3, 1.37), which holds links 7-8 back. Restarted from the
    stall without it, the run ends about 0.06 m from the goal; without ``obstacles[4]``,
    0.14 m. Euclidean shares (``d = -a``) would name the obstacle that presses on the
    last links instead.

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
          self-collision pair (each against its own rho0), exact;
          ``min_clearance_pair`` names the pair (``"link 15/obstacles[4]"``, or two link
          names) and ``min_clearance_iteration`` the iterate.
        - ``min_clearance_last_link`` [m]: over the run, of the last link to any obstacle
          (the paper's Table 2), exact.
        - ``joint_limit_margin`` [rad]: over the run, the smallest distance of any joint
          to its nearer hard limit; None without limits.
        - ``stall_cause``: ``local_minimum`` | ``obstacle`` | ``joint_limit`` |
          ``self_collision`` | ``step`` when the run stalled (``stagnation`` or
          ``blocked``, or ``no_path_found`` after a local run that stalled), else
          None; ``stall_obstacle``: ``"obstacles[k]"`` for ``obstacle``, else None.
        - ``fallback_used``: the local run stalled and the global fallback ran
          (``solver.fallback = "ompl"``); ``global_planning_time`` [s]: its wall time,
          None when it did not run; ``global_path_length`` [rad]: the joint-space
          length of its path, None without one.
        - ``path_length`` [rad]: joint-space length of the recorded rows,
          ``sum |q_{t+1} - q_t|``.
        - ``safety_cuts``: step halvings forced by the continuous collision check.
        - ``joint1_sign_flips``: reversals of joint 1's motion, an oscillation count.
        - ``seconds_per_iteration`` [s].
        - ``parameters``: method, step, alpha [rad], max_step [rad], tolerance [m],
          k_att [J/m^2], k_rep [J m], rho0 [m], rho1 [m], repulsion, hessian, damping,
          and with an orientation goal k_ori [J/rad^2] and orientation_tolerance [rad]
          (None without); fallback, seed, and with a fallback global_planner and
          global_time [s] (None without). The gains, which defaults compute from other parameters
          (``default_k_rep``), are written to 12 significant digits.
    """
    closest, closest_last = closest_approach(result, problem)
    cause, blocking = stall_cause(result, problem)
    obstacle_field = next((f for f in problem.fields if isinstance(f, ObstacleRepulsion)), None)
    barrier = obstacle_field.barrier if obstacle_field is not None else None
    damping = settings.damping or default_damping(settings.step)
    settle = result.settle_iterations
    orientation = next(
        (f for f in problem.goal_fields if isinstance(f, OrientationAttraction)), None
    )
    final_angle = (
        finite_or_none(result.orientation_error[-1])
        if orientation is not None and result.orientation_error.size
        else None
    )
    return {
        "converged": bool(result.converged),
        "reason": result.reason,
        "iterations": int(result.iterations),
        "final_error": finite_or_none(result.final_error),
        "final_orientation_error": final_angle,
        "min_clearance": finite_or_none(closest.clearance),
        "min_clearance_pair": closest.pair,
        "min_clearance_iteration": closest.iteration if closest.pair is not None else None,
        "min_clearance_last_link": finite_or_none(closest_last.clearance),
        "joint_limit_margin": finite_or_none(_min(result.joint_margin)),
        "stall_cause": cause,
        "stall_obstacle": None if blocking is None else f"obstacles[{blocking}]",
        "safety_cuts": int(result.safety_cuts),
        "goal_iteration": int(result.goal_iteration),
        "settle_iterations": None if settle < 0 else int(settle),
        "joint1_sign_flips": sign_flips(result.q[:, 0]),
        "seconds_per_iteration": finite_or_none(result.seconds_per_iteration),
        "fallback_used": bool(result.fallback_used),
        "global_planning_time": result.global_planning_time,
        "global_path_length": result.global_path_length,
        "path_length": float(np.linalg.norm(np.diff(result.q, axis=0), axis=1).sum()),
        "parameters": {
            "method": settings.method,
            "step": settings.step,
            "alpha": settings.alpha,
            "max_step": settings.max_step,
            "tolerance": settings.tolerance,
            "k_att": _tidy(problem.attraction.k_att),
            "k_rep": _tidy(barrier.gain) if barrier is not None else None,
            "rho0": problem.rho0,
            "rho1": barrier.rho1 if barrier is not None else None,
            "repulsion": barrier.profile if barrier is not None else None,
            "hessian": "full" if problem.full_hessian else "paper",
            "damping": dataclasses.asdict(damping),
            "k_ori": _tidy(orientation.k_ori) if orientation is not None else None,
            "orientation_tolerance": (
                settings.orientation_tolerance if orientation is not None else None
            ),
            "fallback": settings.fallback,
            "global_planner": settings.global_planner if settings.fallback != "none" else None,
            "global_time": settings.global_time if settings.fallback != "none" else None,
            "seed": settings.seed,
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
