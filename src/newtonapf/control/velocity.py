"""The controller's step policy: the direction, as a joint velocity within its limits."""

from __future__ import annotations

import numpy as np

from newtonapf.assembly import Model
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import Direction
from newtonapf.solver.policies import StepOutcome, StepPolicy, blocked_joints, clamp_to_limits
from newtonapf.solver.safety import step_is_safe


def scale_to_limits(dq: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``dq`` scaled uniformly so that no joint exceeds its bound.

    Args:
        dq: (nq,) a joint displacement [rad].
        limit: (nq,) largest admissible ``|dq_i|`` [rad], > 0.

    Returns:
        ``dq * min(1, min_i limit_i / |dq_i|)``: the same direction, within every bound.
    """
    a = np.abs(dq)
    ratio = float(np.max(a / limit)) if a.size else 0.0
    return dq / ratio if ratio > 1.0 else dq


def full_speed(d: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``d`` scaled uniformly so that its fastest joint is exactly at its bound.

    Args:
        d: (nq,) a direction.
        limit: (nq,) largest admissible ``|dq_i|`` [rad], > 0.

    Returns:
        (nq,) the scaled displacement [rad]; zeros when ``d`` is zero.
    """
    ratio = float(np.max(np.abs(d) / limit)) if d.size else 0.0
    return d / ratio if ratio > 0.0 else np.zeros_like(d)


class VelocityStep(StepPolicy):
    """One control tick: the direction scaled to the joint velocity limits, cut back until safe.

    The raw direction (Newton's ``-(H + lambda I)^-1 g``, the quadratic model's minimiser,
    or ``-g``) is the displacement the tick would like; it is scaled uniformly so that
    no joint moves faster than its limit over one tick, then limited in acceleration
    (each joint's velocity change is clipped to ``max_joint_acceleration * dt``). The
    continuous check then proves the straight joint path safe or the step is halved,
    never dropped for lack of decrease: a reactive controller moves whenever it safely
    can.

    Args:
        dt: Tick length [s].
        max_joint_velocity: (nq,) joint speed limits [rad/s], > 0.
        max_joint_acceleration: (nq,) joint acceleration limits [rad/s^2], or None.
        max_cuts: Halvings before the tick commands no motion.
    """

    name = "velocity"
    refused = "blocked"

    def __init__(
        self,
        dt: float,
        max_joint_velocity: np.ndarray,
        max_joint_acceleration: np.ndarray | None = None,
        max_cuts: int = 30,
    ) -> None:
        self.dt = float(dt)
        self.max_joint_velocity = np.asarray(max_joint_velocity, dtype=float)
        self.max_joint_acceleration = (
            None if max_joint_acceleration is None
            else np.asarray(max_joint_acceleration, dtype=float)
        )
        self.max_cuts = max_cuts
        self.previous = np.zeros_like(self.max_joint_velocity)

    def command(self, d: np.ndarray) -> np.ndarray:
        """The tick's displacement [rad] for a raw direction ``d`` [rad]: within the limits."""
        dq = scale_to_limits(d, self.max_joint_velocity * self.dt)
        if self.max_joint_acceleration is not None:
            dv = self.max_joint_acceleration * self.dt * self.dt
            dq = np.clip(dq, self.previous - dv, self.previous + dv)
        return dq

    def step(
        self, problem: Problem, ev: Evaluation, model: Model, direction: Direction
    ) -> StepOutcome:
        """See :meth:`StepPolicy.step`."""
        q = ev.state.q
        d, lam = direction.descent(model, blocked_joints(problem, q, model))
        dq = self.command(direction.with_memory(d))
        if not np.any(dq):
            self.previous = np.zeros_like(dq)
            return StepOutcome(False, ev, np.zeros_like(dq), lam, 0, 0, model)
        for cut in range(self.max_cuts + 1):
            trial = clamp_to_limits(problem, q, dq * 0.5**cut)
            ok, end, _ = step_is_safe(problem, ev, trial, duration=self.dt)
            if ok:
                direction.accepted(trial, cut)
                self.previous = trial
                return StepOutcome(True, end, trial, lam, cut, cut, model)
        direction.failed()
        self.previous = np.zeros_like(dq)
        return StepOutcome(False, ev, np.zeros_like(dq), lam, self.max_cuts, self.max_cuts, model)
