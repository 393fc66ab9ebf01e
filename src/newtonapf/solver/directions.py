"""Search directions: Newton, gradient descent and momentum, each with its own memory.

A direction turns the local model into a descent direction and keeps whatever it must
remember between steps (momentum's velocity, Newton's Levenberg-Marquardt boost). The
step policies (:mod:`newtonapf.solver.policies`) only ever call the methods below, so a
policy never asks which method it is driving, and the planner's run loop and the
real-time controller share the same objects.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from newtonapf.assembly import Model
from newtonapf.solver.newton import Damping, newton_step

METHODS = ("newton", "gd", "momentum")


def _unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|``, or ``v`` itself when it is zero."""
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


class Direction(ABC):
    """A search direction with its memory.

    Attributes:
        name: The method's name, one of :data:`METHODS`.
        needs_hessian: Whether :meth:`descent` reads H (only Newton does).
        natural_length: Whether the raw direction has a length of its own worth trying
            in full at every step (Newton's). Without one, the safeguarded search
            starts near the step length it accepted last
            (:class:`~newtonapf.solver.policies.SafeguardedStep`).
    """

    name: str
    needs_hessian: bool = False
    natural_length: bool = False

    def descent(
        self, model: Model, blocked: np.ndarray | None = None
    ) -> tuple[np.ndarray, float]:
        """(direction, lambda): the raw descent direction (``q + d`` lowers u to first order).

        Args:
            model: The local model.
            blocked: (nq,) joints held at a limit; the direction is solved for the others
                only (projected Newton) and is 0 along these.

        Returns:
            d: (nq,) the direction [rad].
            lam: Newton's damping; 0 for gradient methods.
        """
        if blocked is not None and blocked.any():
            free = ~blocked
            d = np.zeros(model.g.shape[0])
            d[free], lam = self._raw(model.restricted(free))
            return d, lam
        return self._raw(model)

    @abstractmethod
    def _raw(self, model: Model) -> tuple[np.ndarray, float]:
        """The direction over every joint of ``model``."""

    def normalised(self, d: np.ndarray) -> np.ndarray:
        """The paper's step direction (eqs. 7-9) from the raw direction ``d``.

        ``q <- q + alpha * normalised(d)``; for Newton and gradient descent this is the
        unit vector ``d / |d|``.
        """
        return _unit(d)

    def scaled(self, d: np.ndarray, max_step: float) -> np.ndarray:
        """The safeguarded policy's trial step from the raw direction ``d`` [rad].

        The policy caps it at ``max_step`` per joint afterwards.
        """
        return self.with_memory(d)

    def with_memory(self, d: np.ndarray) -> np.ndarray:
        """The raw direction combined with the memory (momentum's ``beta v + d``)."""
        return d

    # A memoryless direction (gradient descent) keeps these no-op defaults.
    def accepted(self, dq: np.ndarray, halvings: int) -> None:  # noqa: B027
        """Remember a safeguarded step that was taken after ``halvings`` halvings."""

    def failed(self) -> bool:
        """No step could be taken (every halving was refused): forget the memory.

        Returns:
            Whether forgetting changed the next direction, so a retry may succeed.
        """
        return False


class NewtonDirection(Direction):
    """The damped Newton direction ``-(H + lambda I)^-1 g`` (eq. 2).

    Its memory is the Levenberg-Marquardt boost of the safeguarded policy: a step that
    had to be halved multiplies an extra damping ``boost * scale`` by 4 for the next
    iteration (from 1e-4); a full step divides it by 4 (to 0 below 1e-8). The paper's
    fixed step never changes it.

    Args:
        damping: The damping rule.
    """

    name = "newton"
    needs_hessian = True
    natural_length = True

    def __init__(self, damping: Damping) -> None:
        self.damping = damping
        self.boost = 0.0

    def _raw(self, model: Model) -> tuple[np.ndarray, float]:
        step = newton_step(model, self.damping, self.boost * model.scale)
        return step.dq, step.damping

    def accepted(self, dq: np.ndarray, halvings: int) -> None:
        """See :meth:`Direction.accepted`: the Levenberg-Marquardt update of the boost."""
        if halvings > 0:
            self.boost = max(4.0 * self.boost, 1e-4)
        else:
            self.boost = self.boost / 4.0 if self.boost > 1e-8 else 0.0

    def failed(self) -> bool:
        """See :meth:`Direction.failed`: the boost grows as for a halved step."""
        self.accepted(np.zeros(0), 1)
        return False


def _to_peak(d: np.ndarray, max_step: float) -> np.ndarray:
    """``d`` scaled so that its largest joint move is ``max_step`` [rad]."""
    return d * (max_step / max(float(np.max(np.abs(d))), 1e-300))


class GradientDirection(Direction):
    """Steepest descent, ``-g``.

    Under the safeguarded policy the trial step is ``-g`` scaled so that its largest
    joint move is ``max_step``: gradient descent has no natural step length.
    """

    name = "gd"

    def _raw(self, model: Model) -> tuple[np.ndarray, float]:
        return -model.g, 0.0

    def scaled(self, d: np.ndarray, max_step: float) -> np.ndarray:
        """See :meth:`Direction.scaled`."""
        return _to_peak(d, max_step)


class MomentumDirection(Direction):
    """Gradient descent with momentum (heavy ball): ``v <- beta v + s``.

    Under the paper's policy s is the unit descent direction and the step is
    ``alpha v``. Under the safeguarded policy s is gradient descent's trial step (``-g``
    scaled to a largest joint move of ``max_step``) and v is the previous step actually
    taken, so the trial step is ``beta dq_prev + s``; at beta = 0 both policies give
    gradient descent exactly. In control, s is ``-g`` itself.

    Args:
        beta: Momentum coefficient in [0, 1).
    """

    name = "momentum"

    def __init__(self, beta: float) -> None:
        self.beta = beta
        self.velocity: np.ndarray | None = None

    def _raw(self, model: Model) -> tuple[np.ndarray, float]:
        return -model.g, 0.0

    def normalised(self, d: np.ndarray) -> np.ndarray:
        """See :meth:`Direction.normalised`: ``v <- beta v + d / |d|``, kept as it is."""
        s = _unit(d)
        v = s if self.velocity is None else self.beta * self.velocity + s
        self.velocity = v
        return v

    def scaled(self, d: np.ndarray, max_step: float) -> np.ndarray:
        """See :meth:`Direction.scaled`: ``beta dq_prev + s``, s as gradient descent's."""
        return self.with_memory(_to_peak(d, max_step))

    def with_memory(self, d: np.ndarray) -> np.ndarray:
        """See :meth:`Direction.with_memory`: ``beta dq_prev + d``."""
        return d if self.velocity is None else self.beta * self.velocity + d

    def accepted(self, dq: np.ndarray, halvings: int) -> None:
        """See :meth:`Direction.accepted`: the step taken is the new velocity."""
        self.velocity = dq

    def failed(self) -> bool:
        """See :meth:`Direction.failed`: without the velocity, the next try is plain descent."""
        had = self.velocity is not None
        self.velocity = None
        return had


def make_direction(method: str, damping: Damping, beta: float) -> Direction:
    """The direction object of ``method`` (one of :data:`METHODS`)."""
    if method == "newton":
        return NewtonDirection(damping)
    if method == "gd":
        return GradientDirection()
    if method == "momentum":
        return MomentumDirection(beta)
    raise ValueError(f"unknown method {method!r}")  # SolverSettings validates names
