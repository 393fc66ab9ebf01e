"""The safeguarded step in one compiled call, when the problem's kernels can take it.

:func:`fused_step` is :meth:`newtonapf.solver.policies.SafeguardedStep.step` with the
model before it, run by the problem's kernel (``iterate``, see
:mod:`newtonapf.kernels.iteration`) instead of from Python: the same direction, the same
blocked joints, cap, halvings and continuous check, the same memories (Newton's
Levenberg-Marquardt boost, momentum's velocity, the policy's last halving), read from
the Python objects before the call and written back after it. The NumPy reference path
and problems without such a kernel keep the Python iteration; so does Newton under the
paper's damping rule (its spectrum is the paper policy's).
"""

from __future__ import annotations

import numpy as np

from newtonapf.kernels import iteration as ki
from newtonapf.kernels import tick_common as tc
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import (
    Direction,
    GradientDirection,
    MomentumDirection,
    NewtonDirection,
)

ENABLED = True
"""Whether steps run fused where they can (the equivalence tests turn it off)."""

_CODES = {NewtonDirection: tc.NEWTON, GradientDirection: tc.GD, MomentumDirection: tc.MOMENTUM}


def _configuration(direction: Direction) -> np.ndarray | None:
    """The kernel's ``cfg`` of ``direction``, or None when the kernel cannot take it."""
    code = _CODES.get(type(direction))
    if code is None:
        return None
    cfg = np.zeros(tc.CFG_SIZE)
    cfg[tc.CFG_METHOD] = code
    if code == tc.NEWTON:
        damping = direction.damping
        if damping.lambda_max != 0.0:  # the spectral rule: not in the fused iteration
            return None
        cfg[tc.CFG_SHIFT], cfg[tc.CFG_FLOOR] = damping.shift, damping.floor
    elif code == tc.MOMENTUM:
        cfg[tc.CFG_BETA] = direction.beta
    return cfg


def _memory(direction: Direction, nq: int) -> np.ndarray:
    """(nq + 2,) the direction's memory as the kernel reads it."""
    mem = np.zeros(nq + 2)
    if isinstance(direction, NewtonDirection):
        mem[0] = direction.boost
    elif isinstance(direction, MomentumDirection) and direction.velocity is not None:
        mem[1] = 1.0
        mem[2:] = direction.velocity
    return mem


def _remember(direction: Direction, mem: np.ndarray) -> None:
    """Write the kernel's memory back into ``direction``."""
    if isinstance(direction, NewtonDirection):
        direction.boost = float(mem[0])
    elif isinstance(direction, MomentumDirection):
        direction.velocity = mem[2:].copy() if mem[1] > 0.0 else None


def fused_step(policy, problem: Problem, ev: Evaluation, direction: Direction):
    """One safeguarded step in one kernel call, or None when it cannot run fused.

    Args:
        policy: The :class:`~newtonapf.solver.policies.SafeguardedStep`; its ``level``
            is read and updated.
        problem: The problem; its kernel must have ``iterate``.
        ev: Evaluation at the current configuration (must be safe).
        direction: Newton (with ``lambda_max = 0``), gradient descent or momentum.

    Returns:
        ``(accepted, end, dq, damping, cuts, safety_cuts, model, checks)``, the fields of
        :class:`~newtonapf.solver.policies.StepOutcome` in its order (``end`` is ``ev``
        and ``dq`` zeros when no step was taken), or None.

    Raises:
        FloatingPointError: When the gradient, the Hessian or the step is not finite.
    """
    iterate = getattr(getattr(problem, "_kernel", None), "iterate", None)
    if not ENABLED or iterate is None:
        return None
    cfg = _configuration(direction)
    if cfg is None:
        return None
    nq = problem.nq
    mem = _memory(direction, nq)
    par = np.array([policy.max_step, policy.max_cuts, policy.level, 64.0])
    status, cut, safety, checks, lam, model, dq, end = iterate(ev, cfg, mem, par)
    _remember(direction, mem)
    policy.level = int(par[ki.PAR_LEVEL])
    if status == ki.NUMERICAL:
        raise FloatingPointError("the gradient or the Hessian is not finite")
    if status != ki.ACCEPTED:
        return False, ev, np.zeros(nq), lam, cut, safety, model, checks
    return True, end, dq, lam, cut, safety, model, checks
