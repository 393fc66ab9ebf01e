"""The real-time reactive controller: ``step(q)`` gives the joint velocity of one tick.

One tick (docs/control.md): **law** (the method's direction as a displacement target,
tracked with a gain), **limits** (a jerk-limited online trajectory generator), **check**
(the tick and the braking to rest proved clear), with a bounded cut-back, and the
recovery, evade and safe-stop paths going through the same generator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from newtonapf.control.check import TrackCheck, TrackChecker, joint_room
from newtonapf.control.filter import DEFAULT_HORIZON, ROUTE_MARGIN, SafetyFilter
from newtonapf.control.fused import fused_for
from newtonapf.control.law import DEFAULT_GAIN, TrackingLaw, braking_speed, full_speed
from newtonapf.control.limits import (
    DEFAULT_VELOCITY,
    JointLimits,
    default_velocity_limits,
    per_joint,
    resolve_limits,
)
from newtonapf.control.recovery import recovery_direction
from newtonapf.control.velocity import VelocityStep
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kernels import otg
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import METHODS, make_direction
from newtonapf.solver.newton import Damping
from newtonapf.solver.safety import step_is_safe
from newtonapf.solver.stepper import NumericalError, Stepper

if TYPE_CHECKING:
    from newtonapf.control.route import RouteFallback

__all__ = ["DEFAULT_VELOCITY", "FILTERS", "LAWS", "Command", "Controller", "TickReport",
           "default_velocity_limits"]

FILTERS = ("barrier", "none")
"""``barrier``: the velocity-aware safety filter (:mod:`newtonapf.control.filter`), the
default. ``none``: the nominal target goes straight to the generator and the check."""

LAWS = ("tracking", "legacy")
"""``tracking``: the command law of docs/control.md (the default). ``legacy``: the law
before it, kept as a baseline: the direction scaled to the tick's velocity limit (full
speed, bang-bang), no generator, acceleration clipped only when a limit is given."""

CUTS = (1.0, 0.5, 0.25)
"""The cut-back of a tick's target velocity: each scale tried in turn, then the braking
profile (scale 0). Bounded: at most four checks a tick."""

KINDS = ("nominal", "cut", "safe_stop", "evade", "recovery", "failure")
"""What a tick commanded (:attr:`TickReport.kind`)."""


HOLD_GAP = 1e-3
"""A joint this close to its room's edge [rad], with the descent pushing it out, is held
still and the direction solved for the others (:meth:`Controller._held`)."""


def _threatened(brake: str, last_cut: str, moving: np.ndarray) -> bool:
    """Whether a tick whose braking is not proved safe evades instead of braking.

    It evades when a moving obstacle refused the braking track or the last cut, and
    also when braking ran out of its query budget among moving obstacles: braking is
    then unproved while something is coming, and holding still in its way is what let
    fast obstacles in (docs/control.md). Braking into a static obstacle, a joint limit
    or a self pair is still braking: among static things, less motion is safer.
    """
    if brake == "moving" or last_cut == "moving":
        return True
    return brake == "budget" and bool(np.any(moving))


@dataclass
class Command:
    """The commanded state at the end of the tick, filled in place every tick.

    Attributes:
        q: (nq,) joint positions [rad] (the generator's own integration: smooth).
        qd: (nq,) joint velocities [rad/s].
        qdd: (nq,) joint accelerations [rad/s^2].
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class TickReport:
    """What the last tick did.

    Attributes:
        qdot: (nq,) the commanded velocity at the tick's end [rad/s].
        clearance: Smallest clearance ``rho - rho0`` at the tick's start [m].
        recovery: The tick started inside a forbidden zone and commanded a retreat.
        cuts: Cut-backs of the target before a track was proved (or all of them).
        latency: Compute time of the tick [s].
        evaluation: The evaluation at the tick's start.
        kind: One of :data:`KINDS`.
        goal_error: Position error of the goal frame at the tick's start [m].
        checks: Distance queries of the tick's checks, beyond its own evaluation.
        target: (nq,) the target velocity the generator tracked [rad/s].
    """

    qdot: np.ndarray
    clearance: float
    recovery: bool
    cuts: int
    latency: float
    evaluation: Evaluation = field(repr=False)
    kind: str = "nominal"
    goal_error: float = float("nan")
    checks: int = 0
    target: np.ndarray | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        speed = float(np.max(np.abs(self.qdot))) if self.qdot.size else 0.0
        return (f"TickReport(kind={self.kind!r}, goal_error={self.goal_error:.4g} m, "
                f"clearance={self.clearance:.4g} m, max |qdot|={speed:.4g} rad/s, "
                f"cuts={self.cuts}, checks={self.checks}, latency={self.latency * 1e6:.0f} us)")


class Controller:
    """Reactive control among obstacles that may move: one safe, smooth command per tick.

    Each tick evaluates the world as it stands (whoever drives the loop moves the
    obstacles and the goal), takes the chosen method's direction on the local model as
    a displacement target, tracks it with the gain within the joint velocity limit, and
    passes the target through a jerk-limited trajectory generator
    (:mod:`newtonapf.kernels.otg`; the same profiles as ruckig's velocity interface), so
    no tick changes a joint's velocity by more than ``a dt`` or its acceleration by more
    than ``j dt``. The tick is accepted only when its track, the tick and then braking to
    rest, is proved clear (:mod:`newtonapf.control.check`); else the target is cut back
    (:data:`CUTS`) and, when nothing passes, the arm brakes (:attr:`safe_stops`) or,
    among moving obstacles, evades (:attr:`evasions`). A tick that starts inside a
    forbidden zone commands the fastest retreat (:attr:`recoveries`). A tick never
    raises on the world's state and never returns NaN.

    Args:
        problem: The problem; its world and goal may change between ticks.
        rate: Control rate [Hz].
        max_joint_velocity: Speed limits [rad/s], one number or (nq,); the URDF's by
            default, 1 rad/s for planar and chain robots.
        method: ``newton``, ``gd`` or ``momentum``, as in the planner.
        max_joint_acceleration: Acceleration limits [rad/s^2], one or (nq,); the
            maker's by default (:mod:`newtonapf.control.limits`).
        damping: Newton's damping rule; defaults to the safeguarded planner's without
            its singular-value term.
        beta: Momentum coefficient in [0, 1).
        max_joint_jerk: Jerk limits [rad/s^3], one or (nq,); the maker's by default.
        gain: Tracking gain [1/s] of the command law.
        law: One of :data:`LAWS`.
        max_evals: Distance queries allowed per track check.
        filter: One of :data:`FILTERS` (the tracking law only).
        horizon: Prediction horizon [s] of the filter's moving-obstacle rows.
        fused: Run the tick in one compiled call where the kernels cover the problem
            (:mod:`newtonapf.control.fused`); False keeps the Python tick, its reference.
        fallback: The global fallback (:class:`~newtonapf.control.route.RouteFallback`;
            the tracking law only): after a stall, the tick heads for the waypoints of a
            route planned in the background instead of along the method's direction,
            with the Python tick.

    Raises:
        InputError: On an invalid rate, limit, gain or beta; UnknownNameError on an
            unknown method or law.
    """

    def __init__(
        self,
        problem: Problem,
        rate: float = 1000.0,
        max_joint_velocity: float | np.ndarray | None = None,
        method: str = "newton",
        max_joint_acceleration: float | np.ndarray | None = None,
        damping: Damping | None = None,
        beta: float = 0.9,
        *,
        max_joint_jerk: float | np.ndarray | None = None,
        gain: float = DEFAULT_GAIN,
        law: str = "tracking",
        max_evals: int = 12,
        filter: str = "barrier",  # noqa: A002 - the scene key's name
        horizon: float = DEFAULT_HORIZON,
        fused: bool = True,
        fallback: RouteFallback | None = None,
    ) -> None:
        if isinstance(rate, bool) or not (np.isfinite(rate) and rate > 0):
            raise InputError("control.rate", f"must be a finite number > 0 [Hz], got {rate}")
        if method not in METHODS:
            raise UnknownNameError("control.method", method, METHODS)
        if law not in LAWS:
            raise UnknownNameError("control.law", law, LAWS)
        if filter not in FILTERS:
            raise UnknownNameError("control.filter", filter, FILTERS)
        if isinstance(horizon, bool) or not (np.isfinite(horizon) and horizon >= 0):
            raise InputError("control.horizon", f"must be a finite number >= 0 [s], got {horizon}")
        if not (0.0 <= beta < 1.0):
            raise InputError("control.beta", f"must be in [0, 1), got {beta}")
        if isinstance(gain, bool) or not (np.isfinite(gain) and gain > 0):
            raise InputError("control.gain", f"must be a finite number > 0 [1/s], got {gain}")
        if fallback is not None and law != "tracking":
            raise InputError("solver.fallback", "the controller's fallback needs "
                             f"control.law = \"tracking\", got {law!r}")
        nq = problem.nq
        self.problem = problem
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.law = law
        self.limits: JointLimits = resolve_limits(
            problem.robot, max_joint_velocity, max_joint_acceleration, max_joint_jerk
        )
        self.max_joint_velocity = self.limits.velocity
        # The legacy law clips acceleration only when a limit is given, as it always did.
        legacy_acc = per_joint(max_joint_acceleration, nq, "control.max_joint_acceleration",
                               "rad/s^2")
        self.max_joint_acceleration = (legacy_acc if law == "legacy"
                                       else self.limits.acceleration)
        self.gain = float(gain)
        self.tracking = TrackingLaw(self.gain, self.limits.velocity)
        self.policy = VelocityStep(self.dt, self.limits.velocity, legacy_acc)
        direction = make_direction(method, damping or Damping(lambda_max=0.0), beta)
        self.stepper = Stepper(problem, direction, self.policy)
        self.method = method
        self.max_evals = int(max_evals)
        self.checker = TrackChecker(problem)
        self.filter = (SafetyFilter(problem, self.limits.velocity, self.gain, horizon)
                       if filter == "barrier" else None)
        self.infeasible_ticks = 0
        """Ticks whose filter could not meet every hard row: the least-violating was sent."""
        self.ticks = 0
        self.recoveries = 0
        """Ticks that started inside a forbidden zone and commanded the retreat."""
        self.failures = 0
        """Ticks whose model or direction was not finite: they brake."""
        self.evasions = 0
        """Ticks where no cut of the target was safe among moving obstacles."""
        self.safe_stops = 0
        """Ticks where no cut of the target was proved safe and the arm braked."""
        self._cmd = np.zeros((3, nq))
        self.command = Command(self._cmd[0], self._cmd[1], self._cmd[2])
        self._last: TickReport | None = None
        self._pending: tuple | None = None
        self.fused = fused_for(self) if fused else None
        """The compiled tick, or None (the Python tick runs)."""
        self.fallback = fallback
        self.route_target: np.ndarray | None = None
        """(nq,) the waypoint [rad] the current tick heads for, or None (the method's law)."""
        self.route_ticks = 0
        """Ticks that followed a route of the fallback."""
        self._started = False
        self._track = np.zeros((nq, otg.TRACK_ROWS, 5))
        self._nseg = np.zeros(nq, dtype=np.int64)
        self._end = (np.zeros(nq), np.zeros(nq), np.zeros(nq))

    # -- state -------------------------------------------------------------------------

    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """Start the command from ``q`` [rad] at velocity ``qdot`` (default rest), a = 0."""
        c = self.command
        c.q[:] = q
        c.qd[:] = 0.0 if qdot is None else qdot
        c.qdd[:] = 0.0
        self._started = True
        if self.fused is not None:
            self.fused.reset()
        self.route_target = None
        if self.fallback is not None:
            self.fallback.reset(self.ticks * self.dt)

    # -- the tick --------------------------------------------------------------------

    def step(self, q: np.ndarray, qdot: np.ndarray | None = None) -> np.ndarray:
        """The joint velocity command of one tick at the measured configuration ``q``.

        The full commanded state at the tick's end (position, velocity, acceleration)
        is in :attr:`command`.

        Args:
            q: (nq,) measured configuration [rad].
            qdot: (nq,) measured velocity [rad/s], used only to start the command on
                the first tick (the generator then continues from its own state, so a
                noisy measurement never makes the command jerk).

        Returns:
            (nq,) joint velocity at the tick's end [rad/s], within the limits, finite.

        Raises:
            InputError: If ``q`` has the wrong length or is not finite.
        """
        t0 = time.perf_counter()
        q = np.asarray(q, dtype=float)
        if q.shape != (self.problem.nq,) or not np.all(np.isfinite(q)):
            raise InputError("q", f"must be {self.problem.nq} finite joint angles [rad]")
        if not self._started:
            self.reset(q, qdot)
        route = self._route(q)
        if self.fused is not None:
            kind, cuts, checks, infeasible = self.fused.step(q, self._cmd, route)
            self._count(kind, infeasible)
            if self.fallback is not None:
                self.fallback.observe(self.fused.goal_error())
            self.ticks += 1
            self._last = None
            self._pending = (self._cmd[1].copy(), kind, cuts, checks, self.fused.target.copy(),
                             time.perf_counter() - t0)
            return self._cmd[1].copy()
        ev = self.problem.evaluate(q)
        if self.law == "legacy":
            report = self._legacy(q, ev)
        else:
            report = self._tick(q, ev)
        self.ticks += 1
        self._pending = None
        goal_error = float(np.linalg.norm(self.problem.attraction.error(ev.state)))
        if self.fallback is not None:
            self.fallback.observe(goal_error)
        self._last = TickReport(
            self.command.qd.copy(), ev.clearance.minimum, report[0] == "recovery", report[1],
            time.perf_counter() - t0, ev, report[0], goal_error, report[2], report[3],
        )
        return self.command.qd.copy()

    def _route(self, q: np.ndarray) -> np.ndarray | None:
        """The fallback's waypoint for this tick [rad] (:attr:`route_target`), or None."""
        if self.fallback is None:
            return None
        self.route_target = self.fallback.target(self.ticks * self.dt, q)
        if self.route_target is None:
            return None
        self.route_ticks += 1
        return self.route_target

    def _count(self, kind: str, infeasible: bool) -> None:
        """The counters of a fused tick (the Python tick counts where it decides)."""
        if kind == "recovery":
            self.recoveries += 1
        elif kind == "failure":
            self.failures += 1
        elif kind == "safe_stop":
            self.safe_stops += 1
        elif kind == "evade":
            self.evasions += 1
        if infeasible:
            self.infeasible_ticks += 1

    @property
    def last(self) -> TickReport | None:
        """What the last tick did (built when asked for, after a compiled tick)."""
        if self._last is None and self._pending is not None:
            qd, kind, cuts, checks, target, latency = self._pending
            f = self.fused
            self._last = TickReport(qd, f.clearance_minimum(), kind == "recovery", cuts,
                                    latency, f.evaluation(), kind, f.goal_error(), checks,
                                    target)
        return self._last

    def _tick(self, q: np.ndarray, ev: Evaluation) -> tuple[str, int, int, np.ndarray]:
        """One tick of the tracking law: (kind, cuts, checks, target)."""
        world = self.problem.world
        v = world.obstacle_velocities
        speeds = np.linalg.norm(v, axis=1) if v.size else np.zeros(0)
        moving = speeds > 0.0
        direction = self.stepper.direction
        vmax = self.limits.velocity
        if not ev.clearance.safe:
            self.recoveries += 1
            direction.failed()
            target = full_speed(recovery_direction(self.problem, ev), vmax)
            self._adopt(q, target)
            return "recovery", 0, 0, target
        try:
            # Following a route, the displacement target is the way to its waypoint.
            d = self._direction(ev) if self.route_target is None else self.route_target - q
        except NumericalError:
            self.failures += 1
            direction.failed()
            target = np.zeros(self.problem.nq)
            self._adopt(q, target)
            return "failure", 0, 0, target
        target = self._within_room(q, self._filtered(q, ev, self.tracking.target(d)))
        checks, result = 0, TrackCheck(False, 0, "")
        for cut, s in enumerate(CUTS):
            result = self._check(q, ev, s * target, moving, speeds)
            checks += result.evals
            if result.safe:
                direction.accepted(s * d, cut)
                self._adopt(q, s * target, built=True)
                return ("nominal" if cut == 0 else "cut"), cut, checks, s * target
        direction.failed()
        stop = np.zeros_like(target)
        brake = self._check(q, ev, stop, moving, speeds)
        checks += brake.evals
        if not brake.safe and _threatened(brake.blocker, result.blocker, moving):
            self.evasions += 1
            target = self._evade(ev, speeds)
            self._adopt(q, target)
            return "evade", len(CUTS), checks, target
        self.safe_stops += 1
        self._adopt(q, stop)
        return "safe_stop", len(CUTS), checks, stop

    def _direction(self, ev: Evaluation) -> np.ndarray:
        """The method's raw direction with its memory (the displacement target) [rad]."""
        problem = self.problem
        direction = self.stepper.direction
        try:
            model = problem.model(ev, hessian=direction.needs_hessian)
            if not np.all(np.isfinite(model.g)):
                raise NumericalError("the gradient is not finite")
            d, _ = direction.descent(model, self._held(ev.state.q, model.g))
            d = direction.with_memory(d)
        except (np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError) as e:
            raise NumericalError(str(e) or type(e).__name__) from e
        if not np.all(np.isfinite(d)):
            raise NumericalError("the direction is not finite")
        return d

    def _held(self, q: np.ndarray, g: np.ndarray) -> np.ndarray | None:
        """(nq,) joints held still in the direction: at their room's edge, pushed out.

        As the planner's :func:`~newtonapf.solver.policies.blocked_joints`, with the
        track's room (:func:`~newtonapf.control.check.joint_room`) as the limit and
        :data:`HOLD_GAP` of slack: a joint whose target is cut back at the edge
        (:meth:`_within_room`) only nears it, and a direction still asking it to go on
        would send the other joints along a step meant for all of them.
        """
        room = joint_room(self.problem)
        if room is None:
            return None
        held = ((q <= room[0] + HOLD_GAP) & (g > 0)) | ((q >= room[1] - HOLD_GAP) & (g < 0))
        return held if held.any() else None

    def _box(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) target velocities: the speed limits, and each joint's braking room."""
        vmax = self.limits.velocity
        room = joint_room(self.problem)
        if room is None:
            return -vmax, vmax
        lim = self.limits
        up = braking_speed(room[1] - q, lim.acceleration, lim.jerk)
        down = braking_speed(q - room[0], lim.acceleration, lim.jerk)
        return -np.minimum(vmax, down), np.minimum(vmax, up)

    def _within_room(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """``target`` with each joint whose track would leave its room cut back alone.

        The box keeps a joint's speed within what it can brake from before its limit,
        but not the travel of the tick that reaches that speed: a joint at its limit
        would then make every cut of the whole command leave the room, and the arm
        stop (:func:`newtonapf.kernels.otg.within_room`).
        """
        room = joint_room(self.problem)
        out = np.array(target, dtype=float)
        if room is not None:
            c, lim = self.command, self.limits
            otg.within_room(q, c.qd, c.qdd, out, lim.acceleration, lim.jerk, self.dt,
                            room[0], room[1], HOLD_GAP, out)
        return out

    def _filtered(self, q: np.ndarray, ev: Evaluation, nominal: np.ndarray) -> np.ndarray:
        """The nominal target through the safety filter (or clipped into the box)."""
        lo, hi = self._box(q)
        if self.filter is None:
            return np.clip(nominal, lo, hi)
        margin = 0.0 if self.route_target is None else ROUTE_MARGIN
        out = self.filter(ev, nominal, lo, hi, margin)
        if out.infeasible:
            self.infeasible_ticks += 1
        return out.target

    def _check(self, q: np.ndarray, ev: Evaluation, target: np.ndarray, moving: np.ndarray,
               speeds: np.ndarray) -> TrackCheck:
        """Build the track toward ``target`` from the command state, and check it."""
        c, lim = self.command, self.limits
        p1, v1, a1 = self._end
        t_rest = otg.build_track(q, c.qd, c.qdd, target, lim.acceleration, lim.jerk, self.dt,
                                 self._track, self._nseg, p1, v1, a1)
        return self.checker.check(ev, self._track, self._nseg, self.dt, t_rest, moving,
                                  speeds, self.max_evals)

    def _adopt(self, q: np.ndarray, target: np.ndarray, built: bool = False) -> None:
        """Make the tick toward ``target`` the command (``built``: its track is the last one)."""
        c, lim = self.command, self.limits
        p1, v1, a1 = self._end
        if not built:
            otg.step(q, c.qd, c.qdd, target, lim.acceleration, lim.jerk, self.dt, p1, v1, a1)
        c.q += p1 - q
        c.qd[:] = v1
        c.qdd[:] = a1

    def _evade(self, ev: Evaluation, speeds: np.ndarray) -> np.ndarray:
        """The target when no cut is safe among moving obstacles, and braking is not either.

        Holding still is no answer when an obstacle is coming in: the target is full
        speed along the gradient of the clearances that the obstacles' travel over a few
        ticks threatens (:func:`recovery_direction` with that margin).
        """
        travel = float(speeds.max()) * self.dt if speeds.size else 0.0
        d = recovery_direction(self.problem, ev, margin=4.0 * travel + 1e-4)
        return full_speed(d, self.limits.velocity)

    # -- the law before the tracking law, kept as a baseline ------------------------------

    def _legacy(self, q: np.ndarray, ev: Evaluation) -> tuple[str, int, int, None]:
        """One tick of :data:`LAWS`' ``legacy`` law (as the controller was before)."""
        kind, cuts = "nominal", 0
        if not ev.clearance.safe:
            kind = "recovery"
            self.recoveries += 1
            dq = full_speed(recovery_direction(self.problem, ev), self.limits.velocity * self.dt)
            self.policy.previous = dq
            self.stepper.direction.failed()
        else:
            try:
                out = self.stepper.step(ev)
                dq, cuts = out.dq, out.cuts
                kind = "nominal" if cuts == 0 else "cut"
                if not out.accepted:
                    kind = "safe_stop"
                    if np.any(self.problem.world.obstacle_velocities):
                        kind = "evade"
                        dq = self._legacy_evade(ev)
                    else:
                        self.safe_stops += 1
            except NumericalError:
                kind = "failure"
                self.failures += 1
                dq = np.zeros(self.problem.nq)
        c = self.command
        qd = dq / self.dt
        if not np.all(np.isfinite(qd)):  # pragma: no cover - guarded above
            qd = np.zeros_like(qd)
        c.qdd[:] = (qd - c.qd) / self.dt
        c.qd[:] = qd
        c.q[:] = q + dq
        return kind, cuts, 0, None

    def _legacy_evade(self, ev: Evaluation) -> np.ndarray:
        """The legacy law's evade: full speed along the threatened clearances, halved."""
        self.evasions += 1
        speeds = np.linalg.norm(self.problem.world.obstacle_velocities, axis=1)
        dq = self._evade(ev, speeds) * self.dt
        for cut in range(self.policy.max_cuts + 1):
            trial = dq * 0.5**cut
            if step_is_safe(self.problem, ev, trial, duration=self.dt)[0]:
                dq = trial
                break
        self.policy.previous = dq
        self.stepper.direction.failed()
        return dq
