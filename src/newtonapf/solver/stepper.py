"""One iteration of descent, shared by the planner's run loop and the controller.

A :class:`Stepper` holds a problem, a direction (with its memory) and a step policy. Its
:meth:`Stepper.step` builds the local model at the current evaluation, asks the policy
for a safe step along the direction, and checks that nothing numerical went wrong.
Where the policy can run fused (:meth:`~newtonapf.solver.policies.StepPolicy.fused`:
the safeguarded and paper policies on a compiled problem), model and step are one
kernel call. The
planner (:func:`newtonapf.solver.run.solve`) and the real-time controller both drive
the same object, so the two cannot drift apart.
"""

from __future__ import annotations

import numpy as np

from newtonapf.errors import NewtonAPFError
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import Direction
from newtonapf.solver.policies import StepOutcome, StepPolicy


class NumericalError(NewtonAPFError, ArithmeticError):
    """The model or the step became non-finite, or a factorisation failed.

    A run that meets one ends with ``reason = "numerical_error"``, its trajectory so far
    kept.
    """


class Stepper:
    """The model, the direction and the policy of one iteration.

    Args:
        problem: The problem.
        direction: The search direction, with its memory.
        policy: The step policy.
    """

    def __init__(self, problem: Problem, direction: Direction, policy: StepPolicy) -> None:
        self.problem = problem
        self.direction = direction
        self.policy = policy

    def step(self, ev: Evaluation) -> StepOutcome:
        """One step from ``ev``.

        Raises:
            NumericalError: When g or the step is not finite, or linear algebra failed.
        """
        try:
            out = self.policy.fused(self.problem, ev, self.direction)
            if out is None:
                model = self.problem.model(ev, hessian=self.direction.needs_hessian)
                if not np.all(np.isfinite(model.g)):
                    raise NumericalError("the gradient is not finite")
                out = self.policy.step(self.problem, ev, model, self.direction)
        except (np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError) as e:
            raise NumericalError(str(e) or type(e).__name__) from e
        if out.accepted and not (np.all(np.isfinite(out.dq)) and np.isfinite(out.end.value)):
            raise NumericalError("the step is not finite")
        return out
