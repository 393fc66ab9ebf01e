"""A planning step in one compiled call, when the problem's kernels can take it.

:func:`fused_step` is :meth:`newtonapf.solver.policies.SafeguardedStep.step` (or
:meth:`~newtonapf.solver.policies.PaperStep.step`) with the model before it, run by the
problem's kernel (``iterate``, see :mod:`newtonapf.kernels.iteration`) instead of from
Python: the same direction, the same blocked joints, cap, halvings and continuous
check, the same memories (Newton's Levenberg-Marquardt boost, momentum's velocity, the
safeguarded policy's last halving), read from the Python objects before the call and
written back after it. The NumPy reference path and problems without such a kernel keep
the Python iteration; so does Newton with the other policy's damping rule, and the
paper policy's Newton above 32 free joints (its spectrum is then NumPy's).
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


def _configuration(direction: Direction, paper: bool) -> np.ndarray | None:
    """The kernel's ``cfg`` of ``direction``, or None when the kernel cannot take it.

    Newton's damping rule must be the policy's own kind: the definiteness rule
    (``lambda_max = 0``) under the safeguarded policy, the spectral rule under the
    paper's.
    """
    code = _CODES.get(type(direction))
    if code is None:
        return None
    cfg = np.zeros(tc.CFG_SIZE)
    cfg[tc.CFG_METHOD] = code
    if code == tc.NEWTON:
        damping = direction.damping
        if (damping.lambda_max != 0.0) != paper:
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
        policy: The :class:`~newtonapf.solver.policies.SafeguardedStep` (its ``level``
            is read and updated) or :class:`~newtonapf.solver.policies.PaperStep`.
        problem: The problem; its kernel must have ``iterate``.
        ev: Evaluation at the current configuration (must be safe).
        direction: Newton (with the policy's kind of damping), gradient descent or
            momentum.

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
    paper = policy.name == "paper"
    cfg = _configuration(direction, paper)
    if cfg is None:
        return None
    nq = problem.nq
    mem = _memory(direction, nq)
    par = np.zeros(ki.PAR_SIZE)
    par[ki.PAR_MAX_CUTS], par[ki.PAR_MAX_EVALS] = policy.max_cuts, 64.0
    if paper:
        par[ki.PAR_ALPHA] = policy.alpha
        if isinstance(direction, NewtonDirection):
            par[ki.PAR_EPSILON] = direction.damping.epsilon
            par[ki.PAR_LAMBDA_MAX] = direction.damping.lambda_max
    else:
        par[ki.PAR_MAX_STEP], par[ki.PAR_LEVEL] = policy.max_step, policy.level
    status, cut, safety, checks, lam, model, dq, end = iterate(ev, cfg, mem, par, paper)
    if status == ki.DECLINED:  # nothing changed: the Python iteration decides
        return None
    _remember(direction, mem)
    if not paper:
        policy.level = int(par[ki.PAR_LEVEL])
    if status == ki.NUMERICAL:
        raise FloatingPointError("the gradient or the Hessian is not finite")
    if status != ki.ACCEPTED:
        return False, ev, np.zeros(nq), lam, cut, safety, model, checks
    return True, end, dq, lam, cut, safety, model, checks
