"""One planning iteration of a serial spatial arm in one njit call.

:func:`step` is :mod:`newtonapf.kernels.iteration_planar`'s iteration for the
arms of :class:`~newtonapf.kernels.spatial_problem.SpatialKernel`: the same
orchestration (model, direction, halvings, the retry without momentum's memory), with
the spatial model, step check (:func:`newtonapf.kernels.spatial.step_check`) and
evaluation. The packed arm is one tuple, ``arm = (jp, jax, caps, capj, eep, lim, obst,
hull, pairs, fkind, fpar, flim, sc, reach, after, support)`` (their layout is
:mod:`newtonapf.kernels.spatial`'s); ``cfg``, ``mem`` and ``par`` are those of
:mod:`newtonapf.kernels.iteration`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import iteration as it
from newtonapf.kernels import spatial as ks
from newtonapf.kernels import tick_common as tc

MINIMUM, VALUE = 14, 15
"""Where :func:`newtonapf.kernels.spatial.evaluate`'s tuple has the minimum clearance
and the potential."""


@njit(cache=True, nogil=True)
def _none():
    """What :func:`newtonapf.kernels.spatial.evaluate` returns, empty: no end was taken."""
    return (np.empty((0, 4, 4)), np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 3)),
            np.empty((0, 3)), np.empty(0), np.empty(0), np.empty((0, 3)), np.empty((0, 0)),
            np.empty(0), np.empty((0, 0)), np.empty(0), np.empty(0), np.empty(0), np.inf,
            np.inf, 0)


@njit(cache=True, nogil=True)
def _checked(q0, trial, q_end, start, arm, max_evals):
    """The continuous check of ``trial`` and, when clear, the evaluation at its end.

    Returns:
        (whether the step is safe, its end's evaluation or :func:`_none`).
    """
    org0, axes0, seg_a0, seg_b0, links0, self0, _ = start
    (jp, jax, caps, capj, eep, lim, obst, hull, pairs, fkind, fpar, flim, sc, reach, after,
     support) = arm
    if not ks.step_check(q0, trial, max_evals, org0, axes0, seg_a0, seg_b0, links0, self0,
                         jp, jax, caps, capj, eep, lim, obst, hull, pairs, sc, reach, after,
                         support)[0]:
        return False, _none()
    end = ks.evaluate(q_end, True, jp, jax, caps, capj, eep, lim, obst, hull, pairs, fkind,
                      fpar, flim, sc)
    return end[MINIMUM] > 0.0 and np.isfinite(end[VALUE]), end


@njit(cache=True, nogil=True)
def _halvings(q0, d, cfg, par, start, arm, trial, q_end):
    """The first halving that is safe and lowers u (``SafeguardedStep._halvings``).

    Both ranges of :func:`~newtonapf.kernels.iteration.schedule`, in order; ``start``
    is ``(org0, axes0, seg_a0, seg_b0, links0, self0, u0)``.

    Returns:
        (found, halving, safety cuts, checks, the end's evaluation or :func:`_none`).
    """
    lim, sc = arm[5], arm[12]
    max_evals = int(par[it.PAR_MAX_EVALS])
    limited = sc[ks.SC_HAS_LIMITS] > 0.0
    first, last = it.schedule(cfg, par)
    safety = checks = 0
    for lo, hi in ((first, last), (0, first - 1)):
        for cut in range(lo, hi + 1):
            it.halving(q0, d, cut, lim[0], lim[1], limited, trial, q_end)
            checks += 1
            ok, end = _checked(q0, trial, q_end, start, arm, max_evals)
            if ok and end[VALUE] < start[6]:
                return True, cut, safety, checks, end
            safety += not ok
    return False, last, safety, checks, _none()


@njit(cache=True, nogil=True)
def _try(q0, g, h, scale, start, arm, cfg, mem, par, trial, q_end):
    """``SafeguardedStep._try``: (status, halving, safety cuts, checks, lambda, end)."""
    n = q0.shape[0]
    lim, sc = arm[5], arm[12]
    free = np.empty(n, dtype=np.bool_)
    it.free_joints(q0, g, lim[0], lim[1], sc[ks.SC_HAS_LIMITS] > 0.0, free)
    d = np.empty(n)
    ok, lam = tc.solve_free(g, h, scale, free, cfg, mem, d)
    if not ok:
        return it.NUMERICAL, 0, 0, 0, lam, _none()
    if not it.trial_step(d, cfg, mem, par[it.PAR_MAX_STEP]):
        return it.NO_STEP, 0, 0, 0, lam, _none()
    found, cut, safety, checks, end = _halvings(q0, d, cfg, par, start, arm, trial, q_end)
    status, cut = it.settle(found, cut, cfg, mem, par, trial)
    return status, cut, safety, checks, lam, end


@njit(cache=True, nogil=True)
def _paper(q0, g, h, rows, scale, start, arm, cfg, mem, par, trial, q_end):
    """``PaperStep.step``: (status, halvings, safety cuts, checks, lambda, end)."""
    lim, sc = arm[5], arm[12]
    limited = sc[ks.SC_HAS_LIMITS] > 0.0
    dq = np.empty(q0.shape[0])
    status, lam = it.paper_start(q0, g, h, rows, scale, lim[0], lim[1], limited, cfg, mem,
                                 par, dq)
    if status != it.ACCEPTED:
        return status, 0, 0, 0, lam, _none()
    max_cuts = int(par[it.PAR_MAX_CUTS])
    for cut in range(max_cuts + 1):
        it.halving(q0, dq, cut, lim[0], lim[1], limited, trial, q_end)
        ok, end = _checked(q0, trial, q_end, start, arm, int(par[it.PAR_MAX_EVALS]))
        if ok:
            return it.ACCEPTED, cut, cut, cut + 1, lam, end
    it.forget(cfg, mem)
    return it.REFUSED, max_cuts, max_cuts, max_cuts + 1, lam, _none()


@njit(cache=True, nogil=True)
def step(q0, org0, axes0, seg_a0, seg_b0, ee0, orho0, srho0, links0, self0, u0, nrows0, arm,
         cfg, mem, par, paper):
    """One iteration from an evaluated configuration: model, direction, halvings, end.

    The start is given by its configuration ``q0`` (nq,) [rad], the kernel's state
    arrays ``org0``, ``axes0`` (nq, 3), ``seg_a0``, ``seg_b0`` (L, 3), ``ee0`` (12,),
    its link/obstacle and self-pair distances ``orho0`` (L, M), ``srho0`` (P,) [m], its
    per-link and self-pair clearances ``links0`` (L,), ``self0`` (P,) [m], its
    potential ``u0`` [J] and model rows ``nrows0``; ``mem`` and ``par`` are updated as
    the Python direction and policy update theirs; ``paper`` picks the paper policy.

    Returns:
        ``(status, halvings, safety_cuts, checks, lambda, value, g, scale, dq, q_end,
        end)``, as :func:`newtonapf.kernels.iteration_planar.step`'s, ``end`` being
        :func:`newtonapf.kernels.spatial.evaluate`'s tuple.
    """
    n = q0.shape[0]
    caps, capj, obst, hull, pairs = arm[2], arm[3], arm[6], arm[7], arm[8]
    fkind, fpar, flim, sc = arm[9], arm[10], arm[11], arm[12]
    newton = int(cfg[tc.CFG_METHOD]) == tc.NEWTON
    rows_too = paper and newton  # the spectral rule's B
    rows = np.zeros((nrows0 if rows_too else 0, n))
    drows = np.zeros_like(rows)
    value, g, h, scale = ks.model_rows(q0, org0, axes0, seg_a0, seg_b0, ee0, orho0, srho0,
                                       newton, rows_too, rows, drows, caps, capj, obst, hull,
                                       pairs, fkind, fpar, flim, sc)
    trial = np.zeros(n)
    q_end = q0.copy()
    if not it.finite(g, h):
        return it.NUMERICAL, 0, 0, 0, 0.0, value, g, scale, trial, q_end, _none()
    start = (org0, axes0, seg_a0, seg_b0, links0, self0, u0)
    if paper:
        status, cut, safety, checks, lam, end = _paper(q0, g, h, rows, scale, start, arm, cfg,
                                                       mem, par, trial, q_end)
        return status, cut, safety, checks, lam, value, g, scale, trial, q_end, end
    status, cut, safety, checks, lam, end = _try(q0, g, h, scale, start, arm, cfg, mem, par,
                                                 trial, q_end)
    if it.retry(status, cfg, mem):  # momentum's memory spoiled it: once more without
        again = _try(q0, g, h, scale, start, arm, cfg, mem, par, trial, q_end)
        status, cut, safety, checks, lam, taken = it.merge(
            (status, cut, safety, checks, lam), again[:5], cfg, mem)
        end = again[5] if taken else end
    return status, cut, safety, checks, lam, value, g, scale, trial, q_end, end


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [step]
