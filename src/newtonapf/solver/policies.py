"""Search directions and the two step policies.

- ``paper``: the normalised fixed step of eqs. 7-9, ``q <- q - alpha s`` with ``|s| = 1``.
  The step is accepted whether or not the potential decreases, as in the paper; it is
  only shortened (and the cut counted) when the continuous check finds that it would
  cross a forbidden zone.
- ``safeguarded``: the unnormalised step, capped at ``max_step`` per joint, then halved
  until the potential decreases and the continuous check passes. Newton's damping
  adapts as in Levenberg-Marquardt: a step that had to be halved multiplies an extra
  damping ``boost * scale`` by 4 for the next iteration (from 1e-4), a full step
  divides it by 4 (to 0 below 1e-8). Where Newton's model is good, the step stays pure
  Newton; near singular configurations, where the undamped step points along the
  singular direction and gets cut again and again, it turns towards the gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.assembly import Model
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.newton import Damping, newton_step
from newtonapf.solver.safety import step_is_safe

METHODS = ("newton", "gd", "momentum")
POLICIES = ("safeguarded", "paper")


@dataclass
class StepOutcome:
    """What one policy step did.

    Attributes:
        accepted: Whether a step was taken.
        end: Evaluation at the new configuration (the old one when not accepted).
        dq: (nq,) the step taken [rad] (zeros when not accepted).
        damping: Newton's lambda (0 for gradient methods).
        cuts: Halvings of the step made for safety (paper) or decrease (safeguarded).
        safety_cuts: Halvings made because the step would have crossed a forbidden zone.
    """

    accepted: bool
    end: Evaluation
    dq: np.ndarray
    damping: float
    cuts: int
    safety_cuts: int


class Direction:
    """Search direction of one method, with its memory (momentum).

    Args:
        method: ``newton``, ``gd`` or ``momentum``.
        damping: Newton's damping rule.
        beta: Momentum coefficient in [0, 1).
    """

    def __init__(self, method: str, damping: Damping, beta: float) -> None:
        self.method = method
        self.damping = damping
        self.beta = beta
        self.velocity: np.ndarray | None = None
        self.boost = 0.0

    def descent(self, model: Model, blocked: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """(direction, lambda): the raw descent direction (``q + d`` lowers u).

        Args:
            model: The local model.
            blocked: (nq,) joints held at a limit; the direction is solved for the
                others only (projected Newton), and is 0 along these.
        """
        if blocked is not None and blocked.any():
            free = ~blocked
            d = np.zeros(model.g.shape[0])
            sub = model.restricted(free)
            d[free], lam = self.descent(sub)
            return d, lam
        if self.method == "newton":
            step = newton_step(model, self.damping, self.boost * model.scale)
            return step.dq, step.damping
        return -model.g, 0.0

    def adapt(self, halvings: int) -> None:
        """Levenberg-Marquardt update of the extra damping after a safeguarded step."""
        if halvings > 0:
            self.boost = max(4.0 * self.boost, 1e-4)
        else:
            self.boost = self.boost / 4.0 if self.boost > 1e-8 else 0.0

    def reset(self) -> None:
        """Forget the momentum."""
        self.velocity = None


def clamp_to_limits(problem: Problem, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """The step with its end point clipped into the joint limits (the hard clamp).

    The clipped step is still a straight joint path, so the continuous check applies
    to it unchanged.
    """
    robot = problem.robot
    if not robot.has_limits:
        return dq
    return np.clip(q + dq, robot.lower, robot.upper) - q


def blocked_joints(problem: Problem, q: np.ndarray, model: Model) -> np.ndarray | None:
    """(nq,) joints at a limit whose descent pushes them out of it, or None.

    Those are held still, and the direction is solved for the rest: a joint pressed
    against its limit then no longer spoils the step of the others.
    """
    robot = problem.robot
    if not robot.has_limits:
        return None
    g = model.g
    at_low = (q <= robot.lower) & (g > 0)
    at_high = (q >= robot.upper) & (g < 0)
    blocked = at_low | at_high
    return blocked if blocked.any() else None


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


def paper_step(
    problem: Problem,
    ev: Evaluation,
    model: Model,
    direction: Direction,
    alpha: float,
    max_cuts: int = 40,
) -> StepOutcome:
    """Eqs. 7-9: a step of fixed length alpha [rad] along the normalised direction."""
    d, lam = direction.descent(model, blocked_joints(problem, ev.state.q, model))
    s = _unit(d)
    if direction.method == "momentum":
        v = s if direction.velocity is None else direction.beta * direction.velocity + s
        direction.velocity = v
        dq = alpha * v
    else:
        dq = alpha * s
    q = ev.state.q
    if not np.any(dq):
        return StepOutcome(False, ev, np.zeros_like(dq), lam, 0, 0)
    for cut in range(max_cuts + 1):
        trial = clamp_to_limits(problem, q, dq * 0.5**cut)
        ok, end, _ = step_is_safe(problem, ev, trial)
        if ok:
            return StepOutcome(True, end, trial, lam, cut, cut)
    direction.reset()
    return StepOutcome(False, ev, np.zeros_like(dq), lam, max_cuts, max_cuts)


def safeguarded_step(
    problem: Problem,
    ev: Evaluation,
    model: Model,
    direction: Direction,
    max_step: float,
    max_cuts: int = 40,
) -> StepOutcome:
    """Capped, backtracked step: accept the first halving that lowers u and is safe.

    Backtracking follows the projected path ``clip(q + t d) - q``: joints that would
    leave their limits stop at them while the others go on.
    """
    d, lam = direction.descent(model, blocked_joints(problem, ev.state.q, model))
    if direction.method == "momentum" and direction.velocity is not None:
        d = direction.beta * direction.velocity + d
    elif direction.method == "gd":
        d = d * (max_step / max(float(np.max(np.abs(d))), 1e-300))
    peak = float(np.max(np.abs(d))) if d.size else 0.0
    if peak > max_step:
        d = d * (max_step / peak)
    if not np.any(d):
        return StepOutcome(False, ev, np.zeros_like(d), lam, 0, 0)
    q = ev.state.q
    safety_cuts = 0
    for cut in range(max_cuts + 1):
        trial = clamp_to_limits(problem, q, d * 0.5**cut)
        ok, end, _ = step_is_safe(problem, ev, trial)
        if ok and end.value < ev.value:
            if direction.method == "momentum":
                direction.velocity = trial
            direction.adapt(cut)
            return StepOutcome(True, end, trial, lam, cut, safety_cuts)
        safety_cuts += not ok
    direction.adapt(max_cuts)
    direction.reset()
    return StepOutcome(False, ev, np.zeros_like(d), lam, max_cuts, safety_cuts)
