"""The planner's fallback: when the field stalls, a global path, then Newton at the goal.

:func:`newtonapf.solver.run.solve` calls :func:`fall_back` when ``solver.fallback =
"ompl"`` and its local run stopped short of the goal (``stagnation``, ``blocked`` or
``max_iterations``). The global planner (:func:`~newtonapf.planning.global_plan.plan_path`)
plans from the run's iterates (a route already proved clear, which OMPL may leave at
any of several of its rows); Newton then finishes at the goal from the path's end. The
result's rows are the path, with waypoints added so no joint moves more than
``solver.max_step`` between two (the straight segments are unchanged), followed by the
finishing Newton iterates.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from newtonapf.interrupts import is_interrupt
from newtonapf.planning.global_plan import plan_path
from newtonapf.planning.path import densify
from newtonapf.problem import Problem
from newtonapf.solver.recorder import Recorder
from newtonapf.solver.run import GLOBAL_FALLBACKS, PlanResult, SolverSettings, solve


def _path_rows(problem: Problem, path: np.ndarray) -> dict[str, np.ndarray]:
    """The recorded series of a path's rows, as :class:`PlanResult` holds them."""
    rec = Recorder()
    previous = None
    for q in path:
        ev = problem.evaluate(q)
        _, angle = problem.goal_error(ev.state)
        norm = 0.0 if previous is None else float(np.linalg.norm(q - previous))
        rec.record(ev, angle, norm)
        previous = q
    return rec.arrays()


def fall_back(problem: Problem, local: PlanResult, settings: SolverSettings) -> PlanResult:
    """Replace a stalled local run by a global path and a finishing Newton run.

    Args:
        problem: The problem.
        local: The local run, stopped short of the goal.
        settings: The run's settings (``fallback``, ``global_planner``, ``global_time``,
            ``seed``).

    Returns:
        With a path: the path's rows then the finishing run's, ``reason`` the finishing
        run's (``goal`` or ``settled`` when it got there). Without one: the local run,
        with ``reason = "no_path_found"`` (or ``interrupted`` on Ctrl-C).
        ``fallback_used`` is True either way, and ``local_reason`` keeps the local run's
        own reason.
    """
    return plan_globally(problem, local.q, settings, local=local)


def plan_globally(
    problem: Problem,
    start: np.ndarray,
    settings: SolverSettings,
    local: PlanResult | None = None,
    smooth: bool = True,
    finish: bool = True,
) -> PlanResult:
    """A run made of a global path (and Newton at the goal), as :func:`solve` returns one.

    Args:
        problem: The problem.
        start: (nq,) the start, or (T, nq) a clear route from it [rad] (a local run's
            iterates).
        settings: The settings.
        local: The local run that stalled, if any: its rows are the result when no path
            is found, and its stop reason is kept as ``local_reason``.
        smooth: Shorten the path with Newton steps (see
            :func:`~newtonapf.planning.global_plan.plan_path`).
        finish: Run Newton at the goal from the path's end. Without it (and without
            ``smooth``) the run is OMPL's alone: the benchmarks' OMPL-only peer.

    Returns:
        The run; ``fallback_used`` is True when ``local`` is given.
    """
    t0 = time.perf_counter()
    route = np.array(start, dtype=float).reshape(-1, problem.nq)
    if local is not None:
        stopped = dataclasses.replace(local, fallback_used=True, local_reason=local.reason)
    else:
        stopped = _one_row(problem, route[0])
    try:
        plan = plan_path(problem, route, settings, smooth=smooth)
    except KeyboardInterrupt:
        return dataclasses.replace(stopped, reason="interrupted",
                                   global_planning_time=time.perf_counter() - t0)
    except SystemError as e:  # an interrupt inside numba's dispatcher comes wrapped
        if not is_interrupt(e):
            raise
        return dataclasses.replace(stopped, reason="interrupted",
                                   global_planning_time=time.perf_counter() - t0)
    if plan.path is None:
        return dataclasses.replace(stopped, reason="no_path_found",
                                   global_planning_time=time.perf_counter() - t0)
    rows = _path_rows(problem, densify(plan.path, settings.max_step))
    if finish:
        end = solve(problem, plan.path[-1], dataclasses.replace(settings, fallback="none"))
        tail = {k: getattr(end, k)[1:] for k in rows}
        arrays = {k: np.concatenate([rows[k], tail[k]]) for k in rows}
        converged, reason, cuts = end.converged, end.reason, end.safety_cuts
    else:
        arrays = rows
        pos = np.linalg.norm(rows["p_ee"][-1] - problem.attraction.goal)
        converged = bool(pos < settings.tolerance
                         and rows["orientation_error"][-1] < settings.orientation_tolerance)
        reason, cuts = ("goal" if converged else "no_path_found"), 0
    seconds = time.perf_counter() - t0
    errors = np.linalg.norm(arrays["p_ee"] - problem.attraction.goal, axis=1)
    inside = (errors < settings.tolerance) & (
        arrays["orientation_error"] < settings.orientation_tolerance
    )
    first = int(np.argmax(inside)) if inside.any() else -1
    return PlanResult(
        converged=converged,
        reason=reason,
        iterations=arrays["q"].shape[0] - 1,
        **arrays,
        safety_cuts=cuts,
        goal_iteration=first if converged else -1,
        seconds_per_iteration=stopped.seconds_per_iteration,
        goal=np.array(problem.attraction.goal),
        fallback_used=stopped.fallback_used,
        global_planning_time=seconds,
        global_path_length=plan.length,
        local_reason=stopped.local_reason,
    )


def _one_row(problem: Problem, q: np.ndarray) -> PlanResult:
    """A run of no iterations at ``q`` (checked clear): what OMPL alone starts from."""
    ev = problem.check_start(q)
    arrays = _path_rows(problem, np.array([ev.state.q]))
    return PlanResult(
        converged=False, reason="max_iterations", iterations=0, **arrays, safety_cuts=0,
        goal_iteration=-1, seconds_per_iteration=0.0, goal=np.array(problem.attraction.goal),
    )


GLOBAL_FALLBACKS["ompl"] = fall_back
