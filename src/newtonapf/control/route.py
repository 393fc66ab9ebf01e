"""The controller's global fallback: a route planned in the background, followed by the tick.

When the reactive loop has made no progress toward the goal for ``control.stall_time``
[s] of the controller's own clock (its ticks times ``1 / rate``), :class:`RouteFallback`
takes a :class:`~newtonapf.planning.snapshot.WorldSnapshot` of the live world and asks a
:class:`~newtonapf.planning.background.BackgroundPlanner` for a route from where the arm
is. Asking returns at once and nothing is planned inside a tick: each tick only polls
the plan (a lock).

When a route arrives, the tick follows it as a moving attraction target: the
controller's displacement target becomes ``q_wp - q`` toward the current waypoint
instead of the method's direction (:meth:`~newtonapf.control.Controller.step`). The
tracking law, the safety filter, the generator and the track check are the same on
every tick. The route is cut into waypoints at most :data:`WAYPOINT_SPACING` apart in
every joint; the arm passes one once within :data:`WAYPOINT_TOLERANCE` of it, and the
method's own law takes over again within :data:`END_TOLERANCE` of the route's last
waypoint (a configuration at the goal). When the arm makes no progress toward its waypoint for
``stall_time`` (something moved onto the route), it plans again from where it is
(:attr:`RouteFallback.replans`), and the method's law runs until the new route arrives:
pressed against what blocks the route, the arm is lifted off it by the field's repulsion
(the route's target has none; only the safety filter keeps it clear).

The compiled tick (:mod:`newtonapf.control.fused`) takes the waypoint too: a route is
followed on the same tick as the reactive loop.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import CancelledError
from typing import Any

import numpy as np

from newtonapf.errors import InputError
from newtonapf.fields.repulsion import influence_distance
from newtonapf.planning.background import BackgroundPlanner, PlanFuture
from newtonapf.planning.global_plan import GlobalPath
from newtonapf.planning.path import densify, path_length
from newtonapf.planning.snapshot import WorldSnapshot
from newtonapf.problem import Problem
from newtonapf.solver.run import SolverSettings

DEFAULT_STALL_TIME = 1.0
"""``control.stall_time`` [s]: time without progress after which the fallback plans."""

GOAL_PROGRESS = 1e-3
"""Progress [m]: the goal error must fall this far below its best for the timer to restart."""

WAYPOINT_PROGRESS = 1e-3
"""Progress [rad] toward a waypoint that restarts the route's blocked timer."""

WAYPOINT_SPACING = 0.05
"""Largest change of any joint between two waypoints of a followed route [rad]."""

WAYPOINT_TOLERANCE = 0.1
"""Joint-space distance [rad] within which a waypoint on the way is passed."""

RECHECK = 0.1
"""Time [s] after which a stall held back by a passing obstacle is looked at again."""

END_TOLERANCE = 1e-3
"""Joint-space distance [rad] within which the route's last waypoint is reached.

The last waypoint is a configuration at the goal, so the route is followed to it, not
to within :data:`WAYPOINT_TOLERANCE`: 0.1 rad short of it the arm can be 5 cm from
the goal, in the local minimum the route was planned to leave, and the method's law
would settle there again (the published ``dynamic_fallback`` sweep of 2026-12-20 had 9
runs end by ``duration`` 1.5-6 cm from the goal, after 2-5 replans).
"""


class StallTimer:
    """No progress of a quantity that should fall: its best not bettered for a while.

    Args:
        stall_time: How long without progress is a stall [s], > 0.
        progress: How far below its best the quantity must fall to count as progress.
    """

    def __init__(self, stall_time: float, progress: float) -> None:
        self.stall_time = float(stall_time)
        self.progress = float(progress)
        self.best = math.inf
        self.since = 0.0
        self.deferred = 0.0
        """How long the stall was put off since the last restart [s]."""

    def restart(self, t: float, value: float = math.inf) -> None:
        """Start again at time ``t`` [s] with ``value`` as the best."""
        self.best, self.since, self.deferred = float(value), float(t), 0.0

    def defer(self, delay: float) -> None:
        """Report the stall again ``delay`` [s] from now, not at once."""
        self.since += delay
        self.deferred += delay

    def update(self, t: float, value: float) -> bool:
        """Record ``value`` at time ``t`` [s]; True when stalled (no progress for stall_time)."""
        if value < self.best - self.progress or not math.isfinite(self.best):
            self.restart(t, value)
            return False
        # A tick's rounding must not delay the stall by a tick.
        return t - self.since >= self.stall_time - 1e-9


class Route:
    """A joint path cut into waypoints, and which one the arm is heading for.

    Args:
        path: (K, nq) the planned path [rad]; its straight segments were proved clear.
        q: (nq,) where the arm is now [rad]: it heads first for the nearest waypoint.
    """

    def __init__(self, path: np.ndarray, q: np.ndarray) -> None:
        self.waypoints = densify(np.asarray(path, dtype=float), WAYPOINT_SPACING)
        self.index = int(np.argmin(np.linalg.norm(self.waypoints - q, axis=1)))

    @property
    def length(self) -> float:
        """Joint-space length of the route [rad]."""
        return path_length(self.waypoints)

    @property
    def last(self) -> bool:
        """Whether the arm is heading for the last waypoint."""
        return self.index == self.waypoints.shape[0] - 1

    def advance(self, q: np.ndarray) -> np.ndarray | None:
        """Pass every waypoint within :data:`WAYPOINT_TOLERANCE` of ``q``; the one to head for.

        Returns:
            (nq,) the waypoint [rad], or None when ``q`` is within
            :data:`END_TOLERANCE` of the route's last waypoint (the route is done).
        """
        while np.linalg.norm(self.waypoints[self.index] - q) < WAYPOINT_TOLERANCE:
            if self.last:
                break
            self.index += 1
        if self.last and np.linalg.norm(self.waypoints[self.index] - q) < END_TOLERANCE:
            return None
        return self.waypoints[self.index]


class RouteFallback:
    """The controller's fallback: stall detection, a background plan, the route followed.

    Hand it to the :class:`~newtonapf.control.Controller` (``fallback=``); the
    controller calls :meth:`target` at each tick's start and :meth:`observe` with the
    tick's goal error. ``Scene.controller`` builds one when ``solver.fallback =
    "ompl"``.

    Args:
        problem: The controller's (live) problem: snapshots are taken of it.
        make_problem: Builds the planning thread's own problem of the same scene (see
            :class:`~newtonapf.planning.background.BackgroundPlanner`).
        settings: The planner's settings (``global_planner``, ``global_time``, ``seed``,
            ``tolerance``: no plan once the goal error is within it).
        stall_time: ``control.stall_time`` [s], > 0.

    Raises:
        InputError: On a stall time that is not a finite number > 0.
    """

    def __init__(self, problem: Problem, make_problem: Callable[[], Problem],
                 settings: SolverSettings, stall_time: float = DEFAULT_STALL_TIME) -> None:
        if isinstance(stall_time, bool) or not (math.isfinite(stall_time) and stall_time > 0):
            raise InputError("control.stall_time",
                             f"must be a finite number > 0 [s], got {stall_time}")
        self.problem = problem
        self.make_problem = make_problem
        self.settings = settings
        self.stall_time = float(stall_time)
        self.planner: BackgroundPlanner | None = None
        self.plans = 0
        """Plans asked for."""
        self.replans = 0
        """Plans asked for after the first, or while a route was followed (it was blocked)."""
        self.ended = 0
        """Plans that ended (with a route or without)."""
        self.planning_time = 0.0
        """Wall time of the plans that ended [s]."""
        self.path_length: float | None = None
        """Joint-space length of the last route found [rad]."""
        self.routes = 0
        """Routes received."""
        self.asked: list[float] = []
        """The controller's times [s] at which plans were asked for."""
        self.error: BaseException | None = None
        """What the last plan raised, if it raised (the tick goes on without a route)."""
        self._goal = StallTimer(self.stall_time, GOAL_PROGRESS)
        self._blocked = StallTimer(self.stall_time, WAYPOINT_PROGRESS)
        self.route: Route | None = None
        self._future: PlanFuture | None = None
        self._asked = (0.0, 0.0)  # (controller time, wall time) of the pending request
        self._t = 0.0
        self._q: np.ndarray | None = None

    # -- counters ---------------------------------------------------------------------

    @property
    def used(self) -> bool:
        """Whether a plan was asked for or a route followed."""
        return self.plans > 0 or self.routes > 0

    @property
    def pending(self) -> bool:
        """Whether a plan was asked for and has not arrived."""
        return self._future is not None

    def summary(self) -> dict[str, Any]:
        """The summary keys of ``simulate``'s fallback.

        Returns:
            ``fallback_used``, ``global_planning_time`` [s] (wall time of the plans that
            ended; None before one did), ``global_path_length`` [rad] (the last route's;
            None before one), ``replans``.
        """
        return {"fallback_used": self.used,
                "global_planning_time": self.planning_time if self.ended else None,
                "global_path_length": self.path_length, "replans": self.replans}

    # -- the controller's hooks -----------------------------------------------------

    def reset(self, t: float) -> None:
        """Forget the route and any pending plan; the timers start at ``t`` [s]."""
        if self._future is not None:
            self._future.cancel()
        self._future, self.route = None, None
        self._goal.restart(t)
        self._blocked.restart(t)

    def target(self, t: float, q: np.ndarray) -> np.ndarray | None:
        """At a tick's start: the waypoint to head for [rad], or None for the normal law.

        Polls the pending plan (adopting a route that arrived), passes waypoints, and
        asks for a new plan when the route is blocked.

        Args:
            t: The controller's time [s].
            q: (nq,) the measured configuration [rad].
        """
        self._t, self._q = float(t), q
        self._poll(q)
        if self.route is None:
            return None
        before = self.route.index
        wp = self.route.advance(q)
        if wp is None:
            self.route = None
            self._goal.restart(t)
            return None
        distance = float(np.linalg.norm(wp - q))
        if self.route.index != before:
            self._blocked.restart(t, distance)
        elif (self._blocked.update(t, distance) and not self.pending
              and not self._deferred(self._blocked)):
            # Blocked: plan again from here, and hand the tick back to the method's law
            # meanwhile (its repulsion lifts the arm off whatever it was pressed against).
            self._ask(q)
            self.route = None
            return None
        return wp

    def observe(self, goal_error: float) -> None:
        """After a tick: its goal error [m]; asks for a plan when it stalled far from the goal."""
        if self.route is not None or self.pending or self._q is None:
            return
        if goal_error < self.settings.tolerance:
            self._goal.restart(self._t, goal_error)
        elif self._goal.update(self._t, goal_error) and not self._deferred(self._goal):
            self._ask(self._q)
            self._goal.restart(self._t, goal_error)

    def wait_real_time(self) -> None:
        """Wait until a pending plan has had the wall time the controller's clock ran since.

        A simulation runs faster than real time: without this, a plan would arrive many
        simulated seconds late. Its loop calls this between ticks, so no tick's own time
        is spent waiting.
        """
        if self._future is None:
            return
        lag = (self._t - self._asked[0]) - (time.perf_counter() - self._asked[1])
        if lag > 0.0:
            try:
                self._future.result(timeout=lag)
            except Exception:  # noqa: BLE001 - not done, cancelled, or an error _poll keeps
                return

    def close(self) -> None:
        """Cancel a pending plan and stop the planning thread (a later stall starts one)."""
        if self.planner is not None:
            self.planner.close()
        self.planner, self._future = None, None

    # -- inside --------------------------------------------------------------------

    def passing(self, q: np.ndarray) -> bool:
        """Whether a moving obstacle is within ``rho1`` of the arm at ``q`` (nq,) [rad].

        With the obstacles where they are now: ``rho1`` is the obstacle repulsion's
        reach, beyond which nothing pushes the arm.
        """
        world = self.problem.world
        v = np.asarray(world.obstacle_velocities)
        moving = np.any(v != 0.0, axis=1) if v.size else np.zeros(0, bool)
        if not moving.any():
            return False
        pairs = self.problem.evaluate(q, value=False).clearance.pairs
        if pairs.shape[1] != moving.shape[0]:  # pragma: no cover - one column per obstacle
            return True
        reach = influence_distance(self.problem) - self.problem.rho0
        return bool(np.any(moving & (pairs.min(axis=0) < reach)))

    def _deferred(self, timer: StallTimer) -> bool:
        """Whether a stall that ``timer`` just reported waits for a passing obstacle.

        A moving obstacle in the arm's reach holds the arm back for as long as it passes
        (the reactive avoidance doing its work), and a route planned round where it is
        now is soon a detour. Such a stall is looked at again every :data:`RECHECK`, for
        at most one more ``stall_time``; then the plan is asked for all the same.
        """
        if timer.deferred >= self.stall_time - 1e-9 or not self.passing(self._q):
            return False
        timer.defer(RECHECK)
        return True

    def _ask(self, q: np.ndarray) -> None:
        if self.planner is None:
            self.planner = BackgroundPlanner(self.make_problem, self.settings)
        self._future = self.planner.submit(q, WorldSnapshot.take(self.problem))
        self._asked = (self._t, time.perf_counter())
        self.asked.append(self._t)
        if self.plans > 0 or self.route is not None:
            self.replans += 1
        self.plans += 1

    def _poll(self, q: np.ndarray) -> None:
        future = self._future
        if future is None or not future.done():
            return
        self._future = None
        try:
            plan: GlobalPath = future.result(timeout=0.0)
        except CancelledError:
            return
        except Exception as e:  # noqa: BLE001 - a tick never raises on the planner's state
            self.error = e
            self.ended += 1
            self._goal.restart(self._t)
            return
        self.ended += 1
        self.planning_time += plan.seconds
        if plan.path is None:
            # Nothing within the budget: the normal law goes on (or the old route), and
            # the next stall asks again.
            self._goal.restart(self._t)
            return
        self.routes += 1
        self.path_length = plan.length
        self.route = Route(plan.path, q)
        self._blocked.restart(self._t)

    def follow(self, path: np.ndarray, q: np.ndarray) -> None:
        """Follow ``path`` (K, nq) [rad] from ``q`` now, as if a plan had brought it."""
        self.route = Route(path, q)
        self.routes += 1
        self.path_length = self.route.length
        self._blocked.restart(self._t)


def fallback_summary(fallback: RouteFallback | None) -> dict[str, Any]:
    """The fallback's summary keys (:meth:`RouteFallback.summary`); without one, unused."""
    if fallback is None:
        return {"fallback_used": False, "global_planning_time": None,
                "global_path_length": None, "replans": 0}
    return fallback.summary()
