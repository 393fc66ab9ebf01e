"""Step the controller in simulated time: obstacles moved by the scene, the arm by a plant.

The default plant is kinematic (:class:`KinematicPlant`): the arm is exactly where the
command puts it. ``newtonapf simulate --physics mujoco`` uses
:class:`newtonapf.control.physics.MujocoPlant` instead: the arm's dynamics, tracked by
joint actuators, and MuJoCo's own contacts.
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from newtonapf.control.controller import Controller
from newtonapf.control.motion import WorldMotion
from newtonapf.control.route import fallback_summary
from newtonapf.interrupts import is_interrupt
from newtonapf.problem import Problem
from newtonapf.solver.run import PROGRESS_PERIOD, ProgressReport
from newtonapf.summary import exact_clearances, exact_run_minimum, finite_or_none

REVERSAL_FLOOR = 1e-3
"""Commanded speeds [rad/s] below which a sign change is not counted as a reversal."""


class Plant(Protocol):
    """What the controller drives: it reads the measured state, and is sent the command."""

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` [rad]."""

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """(q [rad], qdot [rad/s]) measured now."""

    def apply(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float) -> None:
        """Track the command (position, velocity, acceleration) for one tick ending at ``t``."""


class KinematicPlant:
    """The arm is where the command puts it: ``q`` is the command's own position."""

    def __init__(self) -> None:
        self._q = np.zeros(0)
        self._qd = np.zeros(0)

    def reset(self, q: np.ndarray) -> None:
        """See :meth:`Plant.reset`."""
        self._q = np.array(q, dtype=float)
        self._qd = np.zeros_like(self._q)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`Plant.measure`."""
        return self._q.copy(), self._qd.copy()

    def apply(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float) -> None:
        """See :meth:`Plant.apply`."""
        self._q = np.array(q, dtype=float)
        self._qd = np.array(qd, dtype=float)


@dataclass(frozen=True)
class SimulationResult:
    """A simulated control run, one row per tick (row 0 at t = 0).

    Attributes:
        reason: ``goal`` | ``duration`` | ``interrupted`` | ``numerical_error``.
        converged: The run ENDED at the goal (position and orientation within their
            tolerances, every pair clear): a held run pushed off the goal is not.
        t: (T + 1,) tick times [s].
        q: (T + 1, nq) measured configurations [rad].
        clearance: (T + 1,) smallest clearance ``rho - rho0`` at each tick [m], with the
            obstacles where they were at that tick's time.
        self_clearance: (T + 1,) smallest self-collision clearance at each tick [m].
        error: (T + 1,) position error of the goal frame [m].
        orientation_error: (T + 1,) its orientation error [rad] (zeros without one).
        qdot: (T, nq) the commanded velocity at the end of each tick [rad/s].
        latency: (T,) compute time of each tick [s].
        recovery: (T,) which ticks were recoveries.
        time_to_goal: First time within the tolerances [s], or None.
        rate: Control rate [Hz].
        has_orientation: Whether the goal has an orientation.
        min_clearance: The run's exact minimum clearance over obstacle and self pairs,
            each minus its own rho0 [m] (``clearance`` holds lower bounds for pairs the
            broad phase found far apart).
        min_self_clearance: Likewise over self pairs only [m].
        q_cmd: (T + 1, nq) commanded positions [rad] (row 0: the start).
        qd_cmd: (T + 1, nq) commanded velocities [rad/s] (row 0: 0).
        qdd_cmd: (T + 1, nq) commanded accelerations [rad/s^2] (row 0: 0).
        kinds: (T,) what each tick commanded (:data:`newtonapf.control.controller.KINDS`).
        at_goal: (T + 1,) which ticks were within the tolerances.
        limits: The limits the controller used (``as_dict`` of its JointLimits).
        counts: The controller's counters: ``safe_stops``, ``evasions``,
            ``infeasible_ticks``, ``failures``.
        extra: Further summary keys from the plant (``contacts``, ``tracking_error``) and
            the controller's global fallback (:func:`newtonapf.control.route.fallback_summary`).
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
    q_cmd: np.ndarray | None = None
    qd_cmd: np.ndarray | None = None
    qdd_cmd: np.ndarray | None = None
    kinds: tuple[str, ...] = ()
    at_goal: np.ndarray | None = None
    limits: dict[str, list[float]] | None = None
    counts: dict[str, int] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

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

    @property
    def time_at_goal(self) -> float:
        """Time [s] spent within the tolerances (ticks at the goal times the tick length)."""
        if self.at_goal is None or not self.at_goal.size:
            return 0.0
        return float(np.count_nonzero(self.at_goal[1:])) / self.rate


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
    plant: Plant | None = None,
) -> SimulationResult:
    """Run ``controller`` from ``q0`` for ``duration`` seconds of simulated time.

    Each tick: move the obstacles to the tick's time (and give the controller their
    known motion over its horizon), measure the arm, ask the controller for its
    command, let the plant track it over one tick. The run stops at the goal (unless
    ``hold``), at the duration, or on KeyboardInterrupt (``interrupted``, every tick so
    far kept).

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
        plant: What the command drives; None for :class:`KinematicPlant`.

    Raises:
        CollisionAtStartError: When ``q0`` is in collision with the world at t = 0.
    """
    dt = controller.dt
    n_ticks = int(math.floor(duration * controller.rate + 1e-9))
    if motion is not None:
        motion.apply(0.0)
    problem.check_start(q0)
    plant = plant or KinematicPlant()
    plant.reset(np.asarray(q0, dtype=float))
    controller.reset(q0)
    q = np.array(q0, dtype=float)
    ts, qs, cl, scl, err, ang, goal = [], [], [], [], [], [], []
    qdots, lat, rec, kinds = [], [], [], []
    cq, cqd, cqdd = [q.copy()], [np.zeros_like(q)], [np.zeros_like(q)]
    has_orientation = len(problem.goal_fields) > 1
    reason, time_to_goal = "duration", None
    tick = 0
    fallback = getattr(controller, "fallback", None)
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
        reached = pos < tolerance and a < orientation_tolerance and c.safe
        goal.append(reached)
        return reached

    try:
        with np.errstate(all="ignore"):
            while True:
                t = tick * dt
                _forecast(controller, motion, t)
                if fallback is not None:
                    fallback.wait_real_time()  # between ticks: no tick's time
                q, qd_meas = plant.measure()
                qdot = controller.step(q, qd_meas)
                ev = controller.last.evaluation
                reached = record(t, ev)
                if reached and time_to_goal is None:
                    time_to_goal = t
                    if not hold:
                        reason = "goal"
                        break
                if tick >= n_ticks:
                    break
                c = controller.command
                qdots.append(qdot)
                lat.append(controller.last.latency)
                rec.append(controller.last.recovery)
                kinds.append(controller.last.kind)
                cq.append(c.q.copy())
                cqd.append(c.qd.copy())
                cqdd.append(c.qdd.copy())
                tick += 1
                if motion is not None:
                    motion.apply(tick * dt)
                plant.apply(c.q, c.qd, c.qdd, tick * dt)
                if not np.all(np.isfinite(plant.measure()[0])):  # pragma: no cover
                    reason = "numerical_error"
                    break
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
    finally:
        if fallback is not None:
            fallback.close()  # a plan still running is cancelled
    # An interrupt can land anywhere in a tick: keep the rows every list has, and the
    # state reached by the last command applied, so no tick is lost.
    rows = min(len(ts), len(qs), len(cl), len(scl), len(err), len(ang), len(goal))
    n = min(len(qdots), len(lat), len(rec), len(kinds), len(cq) - 1, len(cqd) - 1,
            len(cqdd) - 1)
    if n >= rows:
        q_last = plant.measure()[0]
        if np.all(np.isfinite(q_last)):
            del ts[rows:], qs[rows:], cl[rows:], scl[rows:], err[rows:], ang[rows:]
            del goal[rows:]
            q = q_last
            with np.errstate(all="ignore"):
                record(rows * dt, problem.evaluate(q))
            rows += 1
    rows = min(rows, n + 1)
    minimum, self_minimum = _exact_minima(
        problem, motion, ts[:rows], qs[:rows], np.array(cl[:rows]), np.array(scl[:rows])
    )
    nq = problem.nq
    at_goal = np.array(goal[:rows], dtype=bool)
    counts = {"safe_stops": controller.safe_stops, "evasions": controller.evasions,
              "infeasible_ticks": controller.infeasible_ticks, "failures": controller.failures}
    extra = dict(getattr(plant, "summary", dict)())
    extra.update(fallback_summary(fallback))
    return SimulationResult(
        reason=reason,
        converged=bool(rows and at_goal[-1]),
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
        q_cmd=np.array(cq[:rows]).reshape(rows, nq),
        qd_cmd=np.array(cqd[:rows]).reshape(rows, nq),
        qdd_cmd=np.array(cqdd[:rows]).reshape(rows, nq),
        kinds=tuple(kinds[: rows - 1]),
        at_goal=at_goal,
        limits=controller.limits.as_dict(),
        counts=counts,
        extra=extra,
    )


def _forecast(controller: Controller, motion: WorldMotion | None, t: float) -> None:
    """Give the controller's filter the obstacles' known motion over its horizon."""
    filt = getattr(controller, "filter", None)
    if filt is None or motion is None or not motion.moving or filt.horizon <= 0.0:
        return
    filt.forecast = motion.forecast(t, filt.horizon)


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


def velocity_reversals(qd: np.ndarray, floor: float = REVERSAL_FLOOR) -> list[int]:
    """Per joint, the sign changes of its commanded velocity, ignoring ``|qd| < floor``.

    Args:
        qd: (T, nq) commanded velocities [rad/s].
        floor: Speeds below this [rad/s] are skipped, not counted as a sign.
    """
    out = []
    for j in range(qd.shape[1] if qd.ndim == 2 else 0):
        v = qd[:, j]
        s = np.sign(v[np.abs(v) >= floor])
        out.append(int(np.count_nonzero(s[1:] != s[:-1])))
    return out


def peak_rates(x: np.ndarray, rate: float) -> list[float]:
    """Per joint, the largest ``|x[k+1] - x[k]| * rate`` of a sampled command (T + 1, nq)."""
    if x.shape[0] < 2:
        return [0.0] * (x.shape[1] if x.ndim == 2 else 0)
    return [float(v) for v in np.abs(np.diff(x, axis=0)).max(axis=0) * rate]


def simulation_summary(result: SimulationResult) -> dict[str, Any]:
    """The run's headline numbers, with ``plan``'s names where the meaning is the same.

    Returns:
        JSON-able keys: ``converged`` (the run ended at the goal), ``reason``,
        ``final_error`` [m], ``final_orientation_error`` [rad] or None, ``min_clearance``
        [m], ``min_self_clearance`` [m] (None without self pairs), ``time_to_goal`` [s]
        (the first arrival) or None, ``time_at_goal`` [s], ``violations``,
        ``recoveries``, ``safe_stops``, ``evasions``, ``infeasible_ticks``, ``ticks``,
        ``deadline_misses``, ``latency_us`` ``{p50, p99, max}``, ``max_joint_speed``
        [rad/s], ``peak_joint_acceleration`` [rad/s^2] and ``peak_joint_jerk``
        [rad/s^3] per joint (finite differences of the commanded velocity and
        acceleration), ``limits`` ``{velocity, acceleration, jerk}`` per joint as used,
        ``velocity_reversals`` per joint, ``rate`` [Hz], the global fallback's
        ``fallback_used``, ``global_planning_time`` [s], ``global_path_length`` [rad] and
        ``replans`` (docs/planning.md), and the plant's keys (``contacts``,
        ``tracking_error`` with ``--physics mujoco``).
    """
    lat = result.latency * 1e6
    pct = (lambda p: float(np.percentile(lat, p))) if lat.size else (lambda p: None)
    nq = result.q.shape[1]
    qd = result.qd_cmd if result.qd_cmd is not None else np.zeros((1, nq))
    qdd = result.qdd_cmd if result.qdd_cmd is not None else np.zeros((1, nq))
    out = {
        "converged": bool(result.converged),
        "reason": result.reason,
        "final_error": finite_or_none(result.error[-1]),
        "final_orientation_error": (
            finite_or_none(result.orientation_error[-1]) if result.has_orientation else None
        ),
        "min_clearance": finite_or_none(result.min_clearance),
        "min_self_clearance": finite_or_none(result.min_self_clearance),
        "time_to_goal": result.time_to_goal,
        "time_at_goal": result.time_at_goal,
        "violations": result.violations,
        "recoveries": result.recoveries,
        "safe_stops": int(result.counts.get("safe_stops", 0)),
        "evasions": int(result.counts.get("evasions", 0)),
        "infeasible_ticks": int(result.counts.get("infeasible_ticks", 0)),
        "ticks": result.ticks,
        "deadline_misses": result.deadline_misses,
        "latency_us": {"p50": pct(50), "p99": pct(99), "max": float(lat.max()) if lat.size
                       else None},
        "max_joint_speed": float(np.abs(result.qdot).max()) if result.qdot.size else 0.0,
        "peak_joint_acceleration": peak_rates(qd, result.rate),
        "peak_joint_jerk": peak_rates(qdd, result.rate),
        "limits": result.limits,
        "velocity_reversals": velocity_reversals(qd[1:]),
        "rate": result.rate,
    }
    out.update(result.extra)
    return out


def write_simulation_csv(path: str | os.PathLike[str], result: SimulationResult) -> None:
    """Write ``t,q1..qN,qd1..qdN,qdd1..qddN``: the commanded trajectory, row 0 at t = 0.

    Units: s, rad, rad/s, rad/s^2. Each row is the command at the end of the tick that
    ends at ``t`` (row 0: the start, at rest).
    """
    nq = result.q.shape[1]
    q = result.q_cmd if result.q_cmd is not None else result.q
    qd = result.qd_cmd if result.qd_cmd is not None else np.zeros_like(q)
    qdd = result.qdd_cmd if result.qdd_cmd is not None else np.zeros_like(q)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *(f"q{i + 1}" for i in range(nq)), *(f"qd{i + 1}" for i in range(nq)),
                    *(f"qdd{i + 1}" for i in range(nq))])
        for k, t in enumerate(result.t):
            w.writerow([repr(float(t)), *(repr(float(x)) for x in q[k]),
                        *(repr(float(x)) for x in qd[k]), *(repr(float(x)) for x in qdd[k])])
