"""The robot-independent parts of one fused planning iteration.

The planner's safeguarded step (:class:`newtonapf.solver.policies.SafeguardedStep`)
runs in one njit call per iteration (:mod:`newtonapf.kernels.iteration_planar`,
:mod:`newtonapf.kernels.iteration_spatial`): the model, the direction with its memory,
the blocked joints, the cap, the halvings along the clamped path, the continuous check
of each trial and the evaluation at its end. What does not depend on the robot lives
here, written as the reference does it, so the fused iteration and the Python one take
the same steps on the same numbers.

The ``paper`` policy (:class:`newtonapf.solver.policies.PaperStep`) is fused the same
way: its direction (Newton's spectral damped-least-squares rule, or the gradient), the
normalisation of eqs. 7-9 with momentum's velocity, and the safety halvings of the
fixed step, each checked and evaluated at its end.

The direction's configuration and memory are the control tick's (``cfg``, ``mem`` of
:mod:`newtonapf.kernels.tick_common`: method, momentum's beta, the damping rule's shift
and floor; Newton's boost, momentum's velocity). The policy's parameters ``par``
(:data:`PAR_SIZE`,): ``max_step`` [rad], ``max_cuts``, the halving accepted last
(``level``, updated in place) and the check's query budget.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import tick_common as tc
from newtonapf.kernels.dls import DENSE_JOINTS, dls_step

(PAR_MAX_STEP, PAR_MAX_CUTS, PAR_LEVEL, PAR_MAX_EVALS, PAR_ALPHA, PAR_EPSILON,
 PAR_LAMBDA_MAX) = range(7)
PAR_SIZE = 7

ACCEPTED, REFUSED, NO_STEP, NUMERICAL, DECLINED = range(5)
"""What a fused iteration did: a step taken; every halving refused; a zero direction;
a non-finite gradient or Hessian (the run then ends with ``numerical_error``); declined,
nothing changed (the paper policy's spectral rule above
:data:`~newtonapf.kernels.dls.DENSE_JOINTS` free joints, or where the compiled rule
gives up: the Python iteration then decides)."""


@njit(cache=True, nogil=True)
def free_joints(q, g, lower, upper, has_limits, free):
    """:func:`newtonapf.solver.policies.blocked_joints`' complement into ``free`` (nq,)."""
    for k in range(q.shape[0]):
        free[k] = not (has_limits and ((q[k] <= lower[k] and g[k] > 0.0)
                                       or (q[k] >= upper[k] and g[k] < 0.0)))


@njit(cache=True, nogil=True)
def trial_step(d, cfg, mem, max_step):
    """The safeguarded policy's trial step from the raw direction ``d``, in place.

    As ``Direction.scaled`` then the policy's cap: the gradient methods' direction is
    scaled to a peak of ``max_step`` (momentum's then adds ``beta v``), and any step
    whose largest joint move exceeds ``max_step`` is scaled down to it.

    Returns:
        Whether the step is not zero.
    """
    n = d.shape[0]
    method = int(cfg[tc.CFG_METHOD])
    if method != tc.NEWTON:
        peak = 0.0
        for k in range(n):
            peak = max(peak, abs(d[k]))
        f = max_step / max(peak, 1e-300)
        for k in range(n):
            d[k] = d[k] * f
        if method == tc.MOMENTUM and mem[1] > 0.0:
            for k in range(n):
                d[k] = cfg[tc.CFG_BETA] * mem[2 + k] + d[k]
    peak = 0.0
    for k in range(n):
        peak = max(peak, abs(d[k]))
    if peak > max_step:
        f = max_step / peak
        for k in range(n):
            d[k] = d[k] * f
    for k in range(n):
        if d[k] != 0.0:
            return True
    return False


@njit(cache=True, nogil=True)
def halving(q, d, cut, lower, upper, has_limits, trial, q_end):
    """Halving ``cut`` of ``d`` along the clamped path into ``trial``, its end into ``q_end``.

    As :func:`newtonapf.solver.policies.clamp_to_limits` of ``d * 0.5**cut``, and the
    end point ``q + trial`` the check evaluates.
    """
    f = 0.5 ** cut
    for k in range(q.shape[0]):
        x = d[k] * f
        if has_limits:
            x = min(max(q[k] + x, lower[k]), upper[k]) - q[k]
        trial[k] = x
        q_end[k] = q[k] + x


@njit(cache=True, nogil=True)
def schedule(cfg, par):
    """The halvings to try, in order: ``(first, last)`` then ``(0, first - 1)``.

    Newton's step has a natural length: its search starts at the full step. The
    gradient methods' starts one doubling above the halving accepted last.
    """
    last = int(par[PAR_MAX_CUTS])
    first = 0
    if int(cfg[tc.CFG_METHOD]) != tc.NEWTON:
        first = min(max(int(par[PAR_LEVEL]) - 1, 0), last)
    return first, last


@njit(cache=True, nogil=True)
def settle(found, cut, cfg, mem, par, trial):
    """The memories after the halvings; ``(status, halvings)`` of the try."""
    if not found:
        par[PAR_LEVEL] = 0.0
        return REFUSED, int(par[PAR_MAX_CUTS])
    par[PAR_LEVEL] = float(cut)
    tc.accepted(cfg, mem, trial, cut)
    return ACCEPTED, cut


@njit(cache=True, nogil=True)
def forget(cfg, mem):
    """``Direction.failed``: the memory after a refused step; whether a retry may differ."""
    method = int(cfg[tc.CFG_METHOD])
    if method == tc.NEWTON:
        tc.newton_boost_update(mem, 1)
        return False
    if method == tc.MOMENTUM:
        had = mem[1] > 0.0
        mem[1] = 0.0
        return had
    return False


@njit(cache=True, nogil=True)
def retry(status, cfg, mem):
    """After a first try: forget the memory if no step was taken; whether to try again.

    As :meth:`SafeguardedStep.step`: only momentum's dropped velocity can change the
    next direction.
    """
    return (status == REFUSED or status == NO_STEP) and forget(cfg, mem)


@njit(cache=True, nogil=True)
def merge(first, second, cfg, mem):
    """The outcome of a try and its retry, both ``(status, halving, safety, checks, lam)``.

    An accepted retry counts the first try's safety cuts and checks; a refused one
    forgets once more and keeps the first try's outcome with both tries' checks.

    Returns:
        ``(status, halving, safety cuts, checks, lambda, whether the retry's end is taken)``.
    """
    if second[0] == ACCEPTED:
        return ACCEPTED, second[1], first[2] + second[2], first[3] + second[3], second[4], True
    forget(cfg, mem)
    status = NUMERICAL if second[0] == NUMERICAL else first[0]
    return status, first[1], first[2], first[3] + second[3], first[4], False


@njit(cache=True, nogil=True)
def paper_start(q, g, h, rows, scale, lower, upper, has_limits, cfg, mem, par, dq):
    """The joints blocked at a limit, then :func:`paper_direction` over the others."""
    free = np.empty(q.shape[0], dtype=np.bool_)
    free_joints(q, g, lower, upper, has_limits, free)
    return paper_direction(g, h, rows, scale, free, cfg, mem, par, dq)


@njit(cache=True, nogil=True)
def paper_direction(g, h, rows, scale, free, cfg, mem, par, dq):
    """:class:`~newtonapf.solver.policies.PaperStep`'s step ``alpha * normalised(d)`` into dq.

    Newton's ``d`` is the spectral rule's (:func:`newtonapf.kernels.dls.dls_step`, with
    the boost as its extra damping) over the free joints, the gradient methods' ``-g``;
    ``normalised`` is ``d / |d|``, for momentum ``v <- beta v + d / |d|`` (its velocity
    is updated in ``mem``). ``rows`` (K, nq) are the task rows B.

    Returns:
        ``(status, lambda)``: ``ACCEPTED`` when dq is a step to try, else ``NO_STEP``,
        ``NUMERICAL`` or ``DECLINED`` (``mem`` then unchanged).
    """
    n = g.shape[0]
    d = np.zeros(n)
    lam = 0.0
    method = int(cfg[tc.CFG_METHOD])
    if method == tc.NEWTON:
        idx = tc.free_index(free)
        nfree = idx.shape[0]
        anyg = False
        for a in range(nfree):
            anyg = anyg or g[idx[a]] != 0.0
        if anyg:
            if nfree > DENSE_JOINTS:
                return DECLINED, 0.0
            hf = np.empty((nfree, nfree))
            bf = np.empty((rows.shape[0], nfree))
            gf = np.empty(nfree)
            for a in range(nfree):
                gf[a] = g[idx[a]]
                for b in range(nfree):
                    hf[a, b] = h[idx[a], idx[b]]
                for r in range(rows.shape[0]):
                    bf[r, a] = rows[r, idx[a]]
            df = np.empty(nfree)
            lam, _, _, ok = dls_step(hf, bf, gf, scale, cfg[tc.CFG_SHIFT], par[PAR_EPSILON],
                                     par[PAR_LAMBDA_MAX], cfg[tc.CFG_FLOOR], mem[0] * scale,
                                     True, df)
            if not ok:
                return DECLINED, 0.0
            tc.scatter(idx, df, d)
    else:
        tc.free_gradient(g, free, d)
    norm = np.sqrt(np.dot(d, d))
    if norm > 0.0:
        for i in range(n):
            d[i] = d[i] / norm
    if method == tc.MOMENTUM:
        if mem[1] > 0.0:
            for i in range(n):
                d[i] = cfg[tc.CFG_BETA] * mem[2 + i] + d[i]
        mem[1] = 1.0
        for i in range(n):
            mem[2 + i] = d[i]
    alpha = par[PAR_ALPHA]
    step = False
    for i in range(n):
        dq[i] = alpha * d[i]
        step = step or dq[i] != 0.0
    for i in range(n):
        if not np.isfinite(dq[i]):
            return NUMERICAL, lam
    return (ACCEPTED if step else NO_STEP), lam


@njit(cache=True, nogil=True)
def finite(g, h):
    """Whether every entry of g (nq,) and h (nq, nq) or (0, 0) is finite."""
    for a in range(g.shape[0]):
        if not np.isfinite(g[a]):
            return False
    for a in range(h.shape[0]):
        for b in range(h.shape[1]):
            if not np.isfinite(h[a, b]):
                return False
    return True


def warm_up(kernel, ev) -> None:
    """Compile (or load) a problem kernel's fused iteration: its ``iterate`` on ``ev``.

    Newton and momentum (with a velocity, so that the retry runs) are stepped once each
    under both policies with a tiny budget; every branch is compiled by the first call.
    """
    for method in (tc.NEWTON, tc.MOMENTUM):
        cfg = np.zeros(tc.CFG_SIZE)
        cfg[tc.CFG_METHOD], cfg[tc.CFG_SHIFT], cfg[tc.CFG_BETA] = method, 2.0, 0.5
        mem = np.zeros(kernel.nq + 2)
        mem[1] = 1.0
        for policy in (0.0, 1.0):
            par = np.array([0.1, 2.0, 1.0, 4.0, 0.02, 0.1, 0.2])
            kernel.iterate(ev, cfg, mem, par, policy > 0.0)
