"""The legacy law's step policy: the direction at full speed, cut back until safe.

Kept as the baseline ``control.law = "legacy"`` (see :data:`newtonapf.control.controller.LAWS`).
"""

from __future__ import annotations

import numpy as np

from newtonapf.assembly import Model
from newtonapf.control.law import scale_to_limits
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import Direction
from newtonapf.solver.policies import StepOutcome, StepPolicy, blocked_joints, clamp_to_limits
from newtonapf.solver.safety import step_is_safe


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
