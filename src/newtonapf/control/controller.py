"""The real-time reactive controller: ``step(q)`` gives the joint velocity of one tick."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from newtonapf.control.recovery import recovery_direction
from newtonapf.control.velocity import VelocityStep, full_speed
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kinematics.base import Robot
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import METHODS, make_direction
from newtonapf.solver.newton import Damping
from newtonapf.solver.safety import step_is_safe
from newtonapf.solver.stepper import NumericalError, Stepper

DEFAULT_VELOCITY = 1.0
"""Joint speed limit [rad/s] of robots whose model gives none (planar and chain robots)."""


def default_velocity_limits(robot: Robot) -> np.ndarray:
    """(nq,) the robot's own joint speed limits [rad/s]: the URDF's, else 1 rad/s."""
    v = getattr(robot, "velocity_limit", None)
    out = np.full(robot.nq, DEFAULT_VELOCITY)
    if v is not None:
        v = np.asarray(v, dtype=float)
        ok = np.isfinite(v) & (v > 0)
        out[ok] = v[ok]
    return out


def _per_joint(value: float | np.ndarray | None, nq: int, key: str) -> np.ndarray | None:
    """A scalar or (nq,) positive limit as an (nq,) array; None stays None."""
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(nq, float(a))
    if a.shape != (nq,):
        raise InputError(key, f"must be one number or {nq} numbers, got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise InputError(key, "must be finite numbers > 0")
    return a


@dataclass(frozen=True)
class TickReport:
    """What the last tick did.

    Attributes:
        qdot: (nq,) the command [rad/s].
        clearance: Smallest clearance ``rho - rho0`` at the tick's start [m].
        recovery: The tick started inside a forbidden zone and commanded a retreat.
        cuts: Halvings of the command for safety.
        latency: Compute time of the tick [s].
        evaluation: The evaluation at the tick's start.
    """

    qdot: np.ndarray
    clearance: float
    recovery: bool
    cuts: int
    latency: float
    evaluation: Evaluation


class Controller:
    """Reactive control among obstacles that may move: one safe descent step per tick.

    Each tick evaluates the world as it stands (whoever drives the loop moves the
    obstacles and the goal), takes the chosen method's direction on the local model,
    scales it to the joint velocity (and acceleration) limits and cuts it back until
    the continuous check proves the tick's joint path clear. A tick that starts inside
    a forbidden zone commands the retreat that increases the clearance fastest (see
    :mod:`newtonapf.control.recovery`), and is counted in :attr:`recoveries`. A tick
    never raises on the world's state and never returns NaN.

    Args:
        problem: The problem; its world and goal may change between ticks.
        rate: Control rate [Hz].
        max_joint_velocity: Joint speed limits [rad/s], one number or (nq,); defaults to
            the URDF's, and 1 rad/s for planar and chain robots.
        method: ``newton``, ``gd`` or ``momentum``, as in the planner.
        max_joint_acceleration: Optional acceleration limits [rad/s^2], one or (nq,).
        damping: Newton's damping rule; defaults to the safeguarded planner's.
        beta: Momentum coefficient in [0, 1).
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
    ) -> None:
        if isinstance(rate, bool) or not (np.isfinite(rate) and rate > 0):
            raise InputError("control.rate", f"must be a finite number > 0 [Hz], got {rate}")
        if method not in METHODS:
            raise UnknownNameError("control.method", method, METHODS)
        if not (0.0 <= beta < 1.0):
            raise InputError("control.beta", f"must be in [0, 1), got {beta}")
        nq = problem.nq
        vmax = _per_joint(max_joint_velocity, nq, "control.max_joint_velocity")
        self.problem = problem
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.max_joint_velocity = default_velocity_limits(problem.robot) if vmax is None else vmax
        self.max_joint_acceleration = _per_joint(
            max_joint_acceleration, nq, "control.max_joint_acceleration"
        )
        self.policy = VelocityStep(self.dt, self.max_joint_velocity, self.max_joint_acceleration)
        direction = make_direction(method, damping or Damping(lambda_max=0.0), beta)
        self.stepper = Stepper(problem, direction, self.policy)
        self.method = method
        self.ticks = 0
        self.recoveries = 0
        self.failures = 0
        """Ticks whose model or step was not finite: they command no motion."""
        self.evasions = 0
        """Ticks where no cut of the descent step was safe among moving obstacles."""
        self.last: TickReport | None = None

    def _evade(self, ev: Evaluation) -> np.ndarray:
        """The tick when no cut of the descent step is safe among moving obstacles.

        Holding still is no answer when an obstacle is coming in: the tick moves at full
        speed along the gradient of the clearances that the obstacles' travel over a few
        ticks threatens (:func:`recovery_direction` with that margin), halved until the
        moving check passes, or at full speed when none does. Counted in
        :attr:`evasions`.
        """
        self.evasions += 1
        world = self.problem.world
        travel = float(np.max(np.linalg.norm(world.obstacle_velocities, axis=1))) * self.dt
        d = recovery_direction(self.problem, ev, margin=4.0 * travel + 1e-4)
        dq = full_speed(d, self.max_joint_velocity * self.dt)
        for cut in range(self.policy.max_cuts + 1):
            trial = dq * 0.5**cut
            if step_is_safe(self.problem, ev, trial, duration=self.dt)[0]:
                dq = trial
                break
        self.policy.previous = dq
        self.stepper.direction.failed()
        return dq

    def step(self, q: np.ndarray) -> np.ndarray:
        """The joint velocity command of one tick at configuration ``q`` [rad/s].

        Args:
            q: (nq,) measured configuration [rad].

        Returns:
            (nq,) joint velocity [rad/s], within the limits, finite.

        Raises:
            InputError: If ``q`` has the wrong length or is not finite.
        """
        t0 = time.perf_counter()
        q = np.asarray(q, dtype=float)
        if q.shape != (self.problem.nq,) or not np.all(np.isfinite(q)):
            raise InputError("q", f"must be {self.problem.nq} finite joint angles [rad]")
        ev = self.problem.evaluate(q)
        recovery, cuts = False, 0
        if not ev.clearance.safe:
            recovery = True
            self.recoveries += 1
            dq = full_speed(recovery_direction(self.problem, ev), self.max_joint_velocity * self.dt)
            self.policy.previous = dq
            self.stepper.direction.failed()
        else:
            try:
                out = self.stepper.step(ev)
                dq, cuts = out.dq, out.cuts
                if not out.accepted and np.any(self.problem.world.obstacle_velocities):
                    dq = self._evade(ev)
            except NumericalError:
                self.failures += 1
                dq = np.zeros(self.problem.nq)
        qdot = dq / self.dt
        if not np.all(np.isfinite(qdot)):  # pragma: no cover - guarded above
            qdot = np.zeros_like(qdot)
        self.ticks += 1
        self.last = TickReport(qdot, ev.clearance.minimum, recovery, cuts,
                               time.perf_counter() - t0, ev)
        return qdot
