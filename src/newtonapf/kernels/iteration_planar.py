"""One planning iteration of a planar chain in one njit call.

:func:`step` is :meth:`newtonapf.solver.policies.SafeguardedStep.step` (or
:meth:`~newtonapf.solver.policies.PaperStep.step`) with the model before it and the
evaluation at the accepted end after it, on the packed arrays of
:class:`~newtonapf.kernels.planar_problem.PlanarKernel` (see
:mod:`newtonapf.kernels.planar` for their layout and :mod:`newtonapf.kernels.iteration`
for ``cfg``, ``mem`` and ``par``). Every trial is checked by the same conservative
advancement (:func:`newtonapf.kernels.planar.step_check`) and its end evaluated by the
same kernel as the Python iteration's, so both take the same steps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import iteration as it
from newtonapf.kernels import planar as kp
from newtonapf.kernels import tick_common as tc


@njit(cache=True, nogil=True)
def _none(n):
    """What :func:`newtonapf.kernels.planar.evaluate` returns, empty: no end was taken."""
    return (np.empty((0, 2)), np.empty((0, 0)), np.empty(0), np.empty((0, 0)), np.empty(0),
            np.empty(0), np.empty(0), np.inf, np.inf, 0)


@njit(cache=True, nogil=True)
def _checked(q0, trial, q_end, max_evals, joints0, links0, self0, chain, base, cum, obst,
             pairs, fkind, fpar, flim, sc):
    """The continuous check of ``trial`` and, when clear, the evaluation at its end.

    Returns:
        (whether the step is safe, its end's evaluation or :func:`_none`).
    """
    clear, _ = kp.step_check(q0, trial, max_evals, joints0, links0, self0, chain, base, cum,
                             obst, pairs, sc)
    if not clear:
        return False, _none(q0.shape[0])
    end = kp.evaluate(q_end, True, chain, base, obst, pairs, fkind, fpar, flim, sc)
    return end[7] > 0.0 and np.isfinite(end[8]), end


@njit(cache=True, nogil=True)
def _halvings(q0, d, cfg, par, joints0, links0, self0, u0, chain, base, cum, obst, pairs,
              fkind, fpar, flim, sc, trial, q_end):
    """The first halving that is safe and lowers u (``SafeguardedStep._halvings``).

    Both ranges of :func:`~newtonapf.kernels.iteration.schedule`, in order.

    Returns:
        (found, halving, safety cuts, checks, the end's evaluation or :func:`_none`).
    """
    has_limits = sc[kp.HAS_LIMITS] > 0.0
    max_evals = int(par[it.PAR_MAX_EVALS])
    first, last = it.schedule(cfg, par)
    safety = 0
    checks = 0
    for lo, hi in ((first, last), (0, first - 1)):
        for cut in range(lo, hi + 1):
            it.halving(q0, d, cut, chain[2], chain[3], has_limits, trial, q_end)
            checks += 1
            ok, end = _checked(q0, trial, q_end, max_evals, joints0, links0, self0, chain,
                               base, cum, obst, pairs, fkind, fpar, flim, sc)
            if ok and end[8] < u0:
                return True, cut, safety, checks, end
            safety += not ok
    return False, last, safety, checks, _none(q0.shape[0])


@njit(cache=True, nogil=True)
def _try(q0, g, h, scale, joints0, links0, self0, u0, chain, base, cum, obst, pairs, fkind,
         fpar, flim, sc, cfg, mem, par, trial, q_end):
    """``SafeguardedStep._try``: (status, halving, safety cuts, checks, lambda, end)."""
    n = q0.shape[0]
    free = np.empty(n, dtype=np.bool_)
    it.free_joints(q0, g, chain[2], chain[3], sc[kp.HAS_LIMITS] > 0.0, free)
    d = np.empty(n)
    ok, lam = tc.solve_free(g, h, scale, free, cfg, mem, d)
    if not ok:
        return it.NUMERICAL, 0, 0, 0, lam, _none(n)
    if not it.trial_step(d, cfg, mem, par[it.PAR_MAX_STEP]):
        return it.NO_STEP, 0, 0, 0, lam, _none(n)
    found, cut, safety, checks, end = _halvings(
        q0, d, cfg, par, joints0, links0, self0, u0, chain, base, cum, obst, pairs, fkind,
        fpar, flim, sc, trial, q_end)
    status, cut = it.settle(found, cut, cfg, mem, par, trial)
    return status, cut, safety, checks, lam, end


@njit(cache=True, nogil=True)
def _paper(q0, g, h, rows, scale, joints0, links0, self0, chain, base, cum, obst, pairs,
           fkind, fpar, flim, sc, cfg, mem, par, trial, q_end):
    """``PaperStep.step``: (status, halvings, safety cuts, checks, lambda, end)."""
    n = q0.shape[0]
    has_limits = sc[kp.HAS_LIMITS] > 0.0
    dq = np.empty(n)
    status, lam = it.paper_start(q0, g, h, rows, scale, chain[2], chain[3], has_limits, cfg,
                                 mem, par, dq)
    if status != it.ACCEPTED:
        return status, 0, 0, 0, lam, _none(n)
    max_cuts = int(par[it.PAR_MAX_CUTS])
    for cut in range(max_cuts + 1):
        it.halving(q0, dq, cut, chain[2], chain[3], has_limits, trial, q_end)
        ok, end = _checked(q0, trial, q_end, int(par[it.PAR_MAX_EVALS]), joints0, links0,
                           self0, chain, base, cum, obst, pairs, fkind, fpar, flim, sc)
        if ok:
            return it.ACCEPTED, cut, cut, cut + 1, lam, end
    it.forget(cfg, mem)
    return it.REFUSED, max_cuts, max_cuts, max_cuts + 1, lam, _none(n)


@njit(cache=True, nogil=True)
def step(q0, joints0, orho0, srho0, links0, self0, u0, nrows0, chain, base, cum, obst, pairs,
         fkind, fpar, flim, sc, cfg, mem, par, paper):
    """One iteration from an evaluated configuration: model, direction, halvings, end.

    Under the safeguarded policy, or with ``paper`` under the paper's
    (:class:`~newtonapf.solver.policies.PaperStep`: a fixed step along the normalised
    direction, halved only for safety; ``DECLINED`` then leaves everything unchanged).

    The start is given by its configuration ``q0`` (nq,) [rad], joint positions
    ``joints0`` (N + 1, 2) [m], link/circle distances ``orho0`` (N, M) and self-pair
    distances ``srho0`` (P,) [m], per-link and self-pair clearances ``links0`` (N,) and
    ``self0`` (P,) [m], potential ``u0`` [J] and model rows ``nrows0``; then the packed
    problem ``chain`` ... ``sc`` (:mod:`newtonapf.kernels.planar`) and the direction's
    configuration and memory and the policy's parameters ``cfg``, ``mem``, ``par``
    (:mod:`newtonapf.kernels.iteration`); ``mem`` and ``par`` are updated as the Python
    direction and policy update theirs.

    Returns:
        ``(status, halvings, safety_cuts, checks, lambda, value, g, scale, dq, q_end,
        end)``: the status (:data:`~newtonapf.kernels.iteration.ACCEPTED`...), the
        model's potential [J], gradient (nq,) [J/rad] and scale at the start (as
        :func:`newtonapf.kernels.planar.model` returns them; its B, D B and H stay in
        the kernel), the step taken (nq,) [rad] and its end (nq,) [rad], and the end's
        evaluation as :func:`newtonapf.kernels.planar.evaluate` returns it (empty unless
        accepted).
    """
    n = q0.shape[0]
    rows_too = paper and int(cfg[tc.CFG_METHOD]) == tc.NEWTON  # the spectral rule's B
    k = nrows0 if rows_too else 0
    rows = np.zeros((k, n))
    drows = np.zeros((k, n))
    value, g, h, scale = kp.model_rows(q0, joints0, orho0, srho0,
                                       int(cfg[tc.CFG_METHOD]) == tc.NEWTON, rows_too, rows,
                                       drows, chain, obst, pairs, fkind, fpar, flim, sc)
    trial = np.zeros(n)
    q_end = q0.copy()
    if not it.finite(g, h):
        return it.NUMERICAL, 0, 0, 0, 0.0, value, g, scale, trial, q_end, _none(n)
    if paper:
        status, cut, safety, checks, lam, end = _paper(
            q0, g, h, rows, scale, joints0, links0, self0, chain, base, cum, obst, pairs,
            fkind, fpar, flim, sc, cfg, mem, par, trial, q_end)
        return status, cut, safety, checks, lam, value, g, scale, trial, q_end, end
    status, cut, safety, checks, lam, end = _try(
        q0, g, h, scale, joints0, links0, self0, u0, chain, base, cum, obst, pairs, fkind,
        fpar, flim, sc, cfg, mem, par, trial, q_end)
    if it.retry(status, cfg, mem):  # momentum's memory spoiled it: once more without
        again = _try(q0, g, h, scale, joints0, links0, self0, u0, chain, base, cum, obst,
                     pairs, fkind, fpar, flim, sc, cfg, mem, par, trial, q_end)
        status, cut, safety, checks, lam, taken = it.merge(
            (status, cut, safety, checks, lam), again[:5], cfg, mem)
        if taken:
            end = again[5]
    return status, cut, safety, checks, lam, value, g, scale, trial, q_end, end


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [step]
