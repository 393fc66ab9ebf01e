"""Step the controller in simulated time: kinematic integration, obstacles moved by the scene."""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from newtonapf.control.controller import Controller
from newtonapf.control.motion import WorldMotion
from newtonapf.interrupts import is_interrupt
from newtonapf.problem import Problem
from newtonapf.solver.run import PROGRESS_PERIOD, ProgressReport
from newtonapf.summary import exact_clearances, exact_run_minimum, finite_or_none


@dataclass(frozen=True)
class SimulationResult:
    """A simulated control run, one row per tick (row 0 at t = 0).

    Attributes:
        reason: ``goal`` | ``duration`` | ``interrupted`` | ``numerical_error``.
        converged: The goal was reached.
        t: (T + 1,) tick times [s].
        q: (T + 1, nq) configurations [rad].
        clearance: (T + 1,) smallest clearance ``rho - rho0`` at each tick [m].
        self_clearance: (T + 1,) smallest self-collision clearance at each tick [m].
        error: (T + 1,) position error of the goal frame [m].
        orientation_error: (T + 1,) its orientation error [rad] (zeros without one).
        qdot: (T, nq) the command of each tick [rad/s].
        latency: (T,) compute time of each tick [s].
        recovery: (T,) which ticks were recoveries.
        time_to_goal: First time within the tolerances [s], or None.
        rate: Control rate [Hz].
        has_orientation: Whether the goal has an orientation.
        min_clearance: The run's exact minimum clearance over obstacle and self pairs,
            each minus its own rho0 [m] (``clearance`` holds lower bounds for pairs the
            broad phase found far apart).
        min_self_clearance: Likewise over self pairs only [m].
    """

    reason: str
    converged: bool
    t: np.ndarray
    q: np.ndarray
    clearance: np.ndarray
    self_clearance: np.ndarray
    error: np.ndarray
    orientation_error: np.ndarray
    qdot: np.ndarray
    latency: np.ndarray
    recovery: np.ndarray
    time_to_goal: float | None
    rate: float
    has_orientation: bool
    min_clearance: float = math.inf
    min_self_clearance: float = math.inf

    @property
    def ticks(self) -> int:
        """Control ticks run."""
        return int(self.qdot.shape[0])

    @property
    def violations(self) -> int:
        """Ticks that started with a clearance at or below 0."""
        return int(np.count_nonzero(self.clearance <= 0.0))

    @property
    def recoveries(self) -> int:
        """Ticks that commanded a retreat from a forbidden zone."""
        return int(np.count_nonzero(self.recovery))

    @property
    def deadline_misses(self) -> int:
        """Ticks whose compute time exceeded the tick length ``1 / rate``."""
        return int(np.count_nonzero(self.latency > 1.0 / self.rate))


Progress = Callable[[ProgressReport], None]
"""Called with a :class:`~newtonapf.solver.run.ProgressReport` (``iteration`` is the tick)."""


def simulate(
    problem: Problem,
    q0: np.ndarray,
    controller: Controller,
    motion: WorldMotion | None = None,
    duration: float = 10.0,
    hold: bool = False,
    tolerance: float = 0.01,
    orientation_tolerance: float = 0.02,
    progress: Progress | None = None,
) -> SimulationResult:
    """Run ``controller`` from ``q0`` for ``duration`` seconds of simulated time.

    Each tick: move the obstacles to the tick's time, ask the controller for a joint
    velocity at the current configuration, integrate it over one tick. The run stops at
    the goal (unless ``hold``), at the duration, or on KeyboardInterrupt
    (``interrupted``, every tick so far kept).

    Args:
        problem: The controller's problem.
        q0: (nq,) start configuration [rad]; must be clear of every forbidden zone.
        controller: The controller.
        motion: How the obstacles move; None for a static world.
        duration: Simulated time [s].
        hold: Go on for the whole duration after reaching the goal, holding it.
        tolerance: Goal tolerance on the position [m].
        orientation_tolerance: Goal tolerance on the orientation [rad].
        progress: Optional callback, at most every
            :data:`~newtonapf.solver.run.PROGRESS_PERIOD` seconds of wall time.

    Raises:
        CollisionAtStartError: When ``q0`` is in collision with the world at t = 0.
    """
    dt = controller.dt
    n_ticks = int(math.floor(duration * controller.rate + 1e-9))
    if motion is not None:
        motion.apply(0.0)
    problem.check_start(q0)
    q = np.array(q0, dtype=float)
    ts, qs, cl, scl, err, ang = [], [], [], [], [], []
    qdots, lat, rec = [], [], []
    has_orientation = len(problem.goal_fields) > 1
    reason, time_to_goal = "duration", None
    tick = 0
    wall0 = last_report = time.perf_counter()

    def record(t: float, ev) -> bool:
        pos, a = problem.goal_error(ev.state)
        c = ev.clearance
        ts.append(t)
        qs.append(q.copy())
        cl.append(c.minimum)
        scl.append(float(c.self_pairs.min()) if c.self_pairs.size else math.inf)
        err.append(pos)
        ang.append(a)
        return pos < tolerance and a < orientation_tolerance and c.safe

    try:
        with np.errstate(all="ignore"):
            while True:
                t = tick * dt
                qdot = controller.step(q)
                ev = controller.last.evaluation
                reached = record(t, ev)
                if reached and time_to_goal is None:
                    time_to_goal = t
                    if not hold:
                        reason = "goal"
                        break
                if tick >= n_ticks:
                    break
                qdots.append(qdot)
                lat.append(controller.last.latency)
                rec.append(controller.last.recovery)
                q = q + qdot * dt
                if not np.all(np.isfinite(q)):  # pragma: no cover - the controller is finite
                    reason = "numerical_error"
                    break
                tick += 1
                if motion is not None:
                    motion.apply(tick * dt)
                if progress is not None:
                    now = time.perf_counter()
                    if now - last_report >= PROGRESS_PERIOD:
                        last_report = now
                        progress(ProgressReport(
                            tick, err[-1], cl[-1], (now - wall0) / tick,
                            len(ev.prox.obstacle) + len(ev.prox.self_contacts), now - wall0,
                        ))
    except KeyboardInterrupt:
        reason = "interrupted"
    except SystemError as e:  # an interrupt inside numba's dispatcher comes wrapped
        if not is_interrupt(e):
            raise
        reason = "interrupted"
    # An interrupt can land anywhere in a tick: keep the rows every list has, and the
    # state reached by the last command applied, so no tick is lost.
    rows = min(len(ts), len(qs), len(cl), len(scl), len(err), len(ang))
    n = min(len(qdots), len(lat), len(rec))
    if n >= rows and np.all(np.isfinite(q)):
        del ts[rows:], qs[rows:], cl[rows:], scl[rows:], err[rows:], ang[rows:]
        with np.errstate(all="ignore"):
            record(rows * dt, problem.evaluate(q))
        rows += 1
    minimum, self_minimum = _exact_minima(
        problem, motion, ts[:rows], qs[:rows], np.array(cl[:rows]), np.array(scl[:rows])
    )
    nq = problem.nq
    return SimulationResult(
        reason=reason,
        converged=time_to_goal is not None,
        t=np.array(ts[:rows]),
        q=np.array(qs[:rows]).reshape(rows, nq),
        clearance=np.array(cl[:rows]),
        self_clearance=np.array(scl[:rows]),
        error=np.array(err[:rows]),
        orientation_error=np.array(ang[:rows]),
        qdot=np.array(qdots[: rows - 1]).reshape(-1, nq),
        latency=np.array(lat[: rows - 1]),
        recovery=np.array(rec[: rows - 1], dtype=bool),
        time_to_goal=time_to_goal,
        rate=controller.rate,
        has_orientation=has_orientation,
        min_clearance=minimum,
        min_self_clearance=self_minimum,
    )


def _exact_minima(
    problem: Problem,
    motion: WorldMotion | None,
    t: list[float],
    q: list[np.ndarray],
    lower: np.ndarray,
    self_lower: np.ndarray,
) -> tuple[float, float]:
    """The run's exact minimum clearance (all pairs, and self pairs), from its lower bounds.

    Ticks are re-measured with every pair's closest points, the obstacles put back where
    they were at that tick, in order of increasing bound until no tick left can hold a
    smaller value (:func:`newtonapf.summary.exact_run_minimum`); usually one query.
    """
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def at(k: int) -> tuple[np.ndarray, np.ndarray]:
        if k not in cache:
            if motion is not None:
                motion.apply(t[k])
            cache[k] = exact_clearances(problem, q[k])
        return cache[k]

    def smallest(a: np.ndarray) -> float:
        return float(a.min()) if a.size else math.inf

    every = exact_run_minimum(
        lower, lambda k: (min(smallest(at(k)[0]), smallest(at(k)[1])), None)
    )
    own = exact_run_minimum(self_lower, lambda k: (smallest(at(k)[1]), None))
    if motion is not None and cache and t:
        motion.apply(t[-1])  # the world as the run left it
    return every.clearance, own.clearance


def simulation_summary(result: SimulationResult) -> dict[str, Any]:
    """The run's headline numbers, with ``plan``'s names where the meaning is the same.

    Returns:
        JSON-able keys: ``converged``, ``reason``, ``final_error`` [m],
        ``final_orientation_error`` [rad] or None, ``min_clearance`` [m],
        ``min_self_clearance`` [m] (None without self pairs), ``time_to_goal`` [s] or
        None, ``violations``, ``recoveries``, ``ticks``, ``deadline_misses``,
        ``latency_us`` ``{p50, p99, max}``, ``max_joint_speed`` [rad/s], ``rate`` [Hz].
    """
    lat = result.latency * 1e6
    pct = (lambda p: float(np.percentile(lat, p))) if lat.size else (lambda p: None)
    return {
        "converged": bool(result.converged),
        "reason": result.reason,
        "final_error": finite_or_none(result.error[-1]),
        "final_orientation_error": (
            finite_or_none(result.orientation_error[-1]) if result.has_orientation else None
        ),
        "min_clearance": finite_or_none(result.min_clearance),
        "min_self_clearance": finite_or_none(result.min_self_clearance),
        "time_to_goal": result.time_to_goal,
        "violations": result.violations,
        "recoveries": result.recoveries,
        "ticks": result.ticks,
        "deadline_misses": result.deadline_misses,
        "latency_us": {"p50": pct(50), "p99": pct(99), "max": float(lat.max()) if lat.size
                       else None},
        "max_joint_speed": float(np.abs(result.qdot).max()) if result.qdot.size else 0.0,
        "rate": result.rate,
    }


def write_simulation_csv(path: str | os.PathLike[str], result: SimulationResult) -> None:
    """Write ``t,q1..qN``, one row per tick, row 0 at t = 0 [s, rad]."""
    nq = result.q.shape[1]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *(f"q{i + 1}" for i in range(nq))])
        for t, q in zip(result.t, result.q, strict=True):
            w.writerow([repr(float(t)), *(repr(float(x)) for x in q)])
