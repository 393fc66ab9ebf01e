"""The two step policies of the planner, and what they share with the controller.

- ``paper``: the normalised fixed step of eqs. 7-9, ``q <- q - alpha s`` with ``|s| = 1``.
  The step is accepted whether or not the potential decreases, as in the paper; it is
  only shortened (and the cut counted) when the continuous check finds that it would
  cross a forbidden zone.
- ``safeguarded``: the unnormalised step, capped at ``max_step`` per joint, then halved
  until the potential decreases and the continuous check passes. Newton's damping
  adapts as in Levenberg-Marquardt (see :class:`~newtonapf.solver.directions.NewtonDirection`):
  where Newton's model is good, the step stays pure Newton; near singular
  configurations, where the undamped step points along the singular direction and gets
  cut again and again, it turns towards the gradient.

A policy sees the method only through the :class:`~newtonapf.solver.directions.Direction`
interface, never by its name.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from newtonapf.assembly import Model
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.compiled_step import fused_step
from newtonapf.solver.directions import METHODS, Direction
from newtonapf.solver.safety import step_is_safe

__all__ = ["METHODS", "POLICIES", "PaperStep", "SafeguardedStep", "StepOutcome", "StepPolicy"]

POLICIES = ("safeguarded", "paper")


@dataclass(frozen=True)
class StepOutcome:
    """What one step did.

    Attributes:
        accepted: Whether a step was taken.
        end: Evaluation at the new configuration (the old one when not accepted).
        dq: (nq,) the step taken [rad] (zeros when not accepted).
        damping: Newton's lambda (0 for gradient methods).
        cuts: Halvings of the step, for safety or for decrease.
        safety_cuts: Halvings made because the step would have crossed a forbidden zone.
        model: The local model the step was computed from.
        checks: Continuous checks of a trial step (:func:`step_is_safe` calls, each
            ending with an evaluation of the trial's end when the path is clear) that
            the step made.
    """

    accepted: bool
    end: Evaluation
    dq: np.ndarray
    damping: float
    cuts: int
    safety_cuts: int
    model: Model
    checks: int = 0


def clamp_to_limits(problem: Problem, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """The step with its end point clipped into the joint limits (the hard clamp).

    The clipped step is still a straight joint path, so the continuous check applies
    to it unchanged. With a joint-limit field, a clipped end lies on the barrier's pole
    only when its rho0 is 0; the check refuses that end (the pole is a forbidden zone),
    so the step is halved instead of evaluated there.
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
    blocked = ((q <= robot.lower) & (g > 0)) | ((q >= robot.upper) & (g < 0))
    return blocked if blocked.any() else None


class StepPolicy(ABC):
    """How far to go along a direction, and what to do when the way is not clear.

    Attributes:
        name: The policy's name, one of :data:`POLICIES`.
        refused: The run's stop reason when no step can be taken.
        min_step: Step norm [rad] below which a step counts as vanished (0: never).
    """

    name: str
    refused: str
    min_step: float = 0.0

    @abstractmethod
    def step(
        self, problem: Problem, ev: Evaluation, model: Model, direction: Direction
    ) -> StepOutcome:
        """One step from ``ev`` along ``direction`` on ``model``."""

    def fused(
        self, problem: Problem, ev: Evaluation, direction: Direction
    ) -> StepOutcome | None:
        """The model and :meth:`step` in one compiled call, or None where it cannot run.

        The default never can; see :class:`SafeguardedStep`.
        """
        return None


class PaperStep(StepPolicy):
    """Eqs. 7-9: a step of fixed length alpha [rad] along the normalised direction.

    Args:
        alpha: Step length [rad].
        max_cuts: Safety halvings before the step is refused.
    """

    name = "paper"
    refused = "blocked"

    def __init__(self, alpha: float, max_cuts: int = 40) -> None:
        self.alpha = alpha
        self.max_cuts = max_cuts

    def fused(
        self, problem: Problem, ev: Evaluation, direction: Direction
    ) -> StepOutcome | None:
        """See :meth:`StepPolicy.fused`: :func:`newtonapf.solver.compiled_step.fused_step`."""
        out = fused_step(self, problem, ev, direction)
        return None if out is None else StepOutcome(*out)

    def step(
        self, problem: Problem, ev: Evaluation, model: Model, direction: Direction
    ) -> StepOutcome:
        """See :meth:`StepPolicy.step`."""
        q = ev.state.q
        d, lam = direction.descent(model, blocked_joints(problem, q, model))
        dq = self.alpha * direction.normalised(d)
        if not np.any(dq):
            return StepOutcome(False, ev, np.zeros_like(dq), lam, 0, 0, model)
        for cut in range(self.max_cuts + 1):
            trial = clamp_to_limits(problem, q, dq * 0.5**cut)
            ok, end, _ = step_is_safe(problem, ev, trial)
            if ok:
                return StepOutcome(True, end, trial, lam, cut, cut, model, cut + 1)
        direction.failed()
        return StepOutcome(
            False, ev, np.zeros_like(dq), lam, self.max_cuts, self.max_cuts, model,
            self.max_cuts + 1,
        )


class SafeguardedStep(StepPolicy):
    """Capped, backtracked step: accept the first halving that lowers u and is safe.

    Backtracking follows the projected path ``clip(q + t d) - q``: joints that would
    leave their limits stop at them while the others go on.

    A direction without a natural length (gradient descent, momentum: see
    :attr:`~newtonapf.solver.directions.Direction.natural_length`) is scaled to a peak
    of ``max_step`` and usually needs many halvings. For those the search remembers
    the halving k accepted last and starts at k - 1 (one doubling above it): the trial
    grows while it is accepted and shrinks when it is not, so a step usually takes
    one or two checks instead of k + 1. When no halving from there is accepted, the
    larger steps it skipped (halvings 0 to k - 2) are tried, so a step is refused
    only when every halving 0 to ``max_cuts`` is, as without the memory. Newton's
    step has a natural length, and its search always starts at the full step.

    Args:
        max_step: Largest joint move of one step [rad].
        min_step: Step norm [rad] below which the step has vanished.
        max_cuts: Halvings before the step is refused.
    """

    name = "safeguarded"
    refused = "stagnation"

    def __init__(self, max_step: float, min_step: float = 1e-12, max_cuts: int = 40) -> None:
        self.max_step = max_step
        self.min_step = min_step
        self.max_cuts = max_cuts
        self.level = 0
        """The halving accepted by the last step (directions without a natural length)."""

    def fused(
        self, problem: Problem, ev: Evaluation, direction: Direction
    ) -> StepOutcome | None:
        """See :meth:`StepPolicy.fused`: :func:`newtonapf.solver.compiled_step.fused_step`."""
        out = fused_step(self, problem, ev, direction)
        return None if out is None else StepOutcome(*out)

    def step(
        self, problem: Problem, ev: Evaluation, model: Model, direction: Direction
    ) -> StepOutcome:
        """See :meth:`StepPolicy.step`.

        When no halving is accepted and the direction's memory was what spoiled it
        (momentum pointing uphill), the memory is dropped and the step tried once more.
        """
        out = self._try(problem, ev, model, direction)
        if not out.accepted and direction.failed():
            retry = self._try(problem, ev, model, direction)
            if retry.accepted:
                return replace(retry, safety_cuts=out.safety_cuts + retry.safety_cuts,
                               checks=out.checks + retry.checks)
            direction.failed()
            return replace(out, checks=out.checks + retry.checks)
        return out

    def _try(
        self, problem: Problem, ev: Evaluation, model: Model, direction: Direction
    ) -> StepOutcome:
        q = ev.state.q
        d, lam = direction.descent(model, blocked_joints(problem, q, model))
        d = direction.scaled(d, self.max_step)
        peak = float(np.max(np.abs(d))) if d.size else 0.0
        if peak > self.max_step:
            d = d * (self.max_step / peak)
        if not np.any(d):
            return StepOutcome(False, ev, np.zeros_like(d), lam, 0, 0, model)
        start = 0 if direction.natural_length else min(max(self.level - 1, 0), self.max_cuts)
        cut, end, trial, safety_cuts, checks = self._halvings(
            problem, ev, d, start, self.max_cuts)
        if end is None and start > 0:  # the larger steps the memory skipped
            cut, end, trial, more_cuts, more = self._halvings(problem, ev, d, 0, start - 1)
            safety_cuts += more_cuts
            checks += more
        if end is None:
            self.level = 0
            return StepOutcome(
                False, ev, np.zeros_like(d), lam, self.max_cuts, safety_cuts, model, checks
            )
        self.level = cut
        direction.accepted(trial, cut)
        return StepOutcome(True, end, trial, lam, cut, safety_cuts, model, checks)

    def _halvings(
        self, problem: Problem, ev: Evaluation, d: np.ndarray, first: int, last: int
    ) -> tuple[int, Evaluation | None, np.ndarray | None, int, int]:
        """The first halving in ``first..last`` of ``d`` that is safe and lowers u.

        Returns:
            (halving, end evaluation or None, step or None, safety cuts, checks).
        """
        q = ev.state.q
        safety_cuts = 0
        for cut in range(first, last + 1):
            trial = clamp_to_limits(problem, q, d * 0.5**cut)
            ok, end, _ = step_is_safe(problem, ev, trial)
            if ok and end.value < ev.value:
                return cut, end, trial, safety_cuts, cut - first + 1
            safety_cuts += not ok
        return last, None, None, safety_cuts, last - first + 1
