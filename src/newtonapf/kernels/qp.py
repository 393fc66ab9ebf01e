"""A compiled solver for the safety filter's QP: a projection with box bounds and soft rows.

The problem, for ``x`` in R^n with m general rows:

    minimise   1/2 sum_i w_i (x_i - x0_i)^2  +  sum_k mu_k max(0, b_k - a_k . x)
    subject to lo <= x <= hi,

a weighted projection of ``x0`` on the box, with every row ``a_k . x >= b_k`` softened
by an exact (L1) penalty ``mu_k``: when the rows can be met together, the solution meets
them all (for ``mu`` above the rows' multipliers) and is the QP's; when they cannot, it
is the least-violating point, violations weighted by ``mu``. It is never infeasible.

It is solved in its dual. With the box written as rows too (``x_i >= lo_i`` and
``-x_i >= -hi_i``, hard: multipliers unbounded above), the dual is a bound-constrained
concave quadratic,

    max  -1/2 lambda^T Q lambda + c^T lambda,   0 <= lambda_k <= mu_k,
    Q = A W^-1 A^T,  c = b - A x0,  x = x0 + W^-1 A^T lambda,

solved exactly by an active-set method on the bounds of lambda (each iteration either
fixes a multiplier at a bound or frees one; the reduced systems are solved by Cholesky
with a tiny regularisation, as Q is singular when rows outnumber joints). Box rows enter
lazily: only those of joints that the current solution pushes beyond their bounds, so
the dual has tens of rows, not ``m + 2n``. A warm start from the previous tick's
multipliers usually ends in a single iteration.
"""

from __future__ import annotations

import numpy as np
from numba import njit

OK, MAX_ITER = 0, 1
"""Status codes of :func:`solve`: converged; stopped at the iteration limit."""

HARD = 1e300
"""The upper bound of a box row's multiplier (a hard row)."""


@njit(cache=True, nogil=True)
def _bqp(q, c, lo, hi, lam, nrow, fixed, g, d, chol, max_iter):
    """Minimise ``1/2 l^T Q l - c^T l`` over ``lo <= l <= hi`` for the first ``nrow`` rows.

    An active-set method on the bounds (``fixed[k]``: -1 at lo, +1 at hi, 0 free),
    warm-started from ``lam`` (clipped). Returns the iterations, or -1 at the limit.
    """
    for k in range(nrow):
        if lam[k] <= lo[k]:
            lam[k] = lo[k]
            fixed[k] = -1
        elif lam[k] >= hi[k]:
            lam[k] = hi[k]
            fixed[k] = 1
        else:
            fixed[k] = 0
    tr = 0.0
    for k in range(nrow):
        tr += q[k, k]
    reg = 1e-13 * tr + 1e-300
    for it in range(max_iter):
        for k in range(nrow):
            s = -c[k]
            for m in range(nrow):
                s += q[k, m] * lam[m]
            g[k] = s
        # Newton step on the free variables: Q_FF d_F = -g_F.
        nfree = 0
        for k in range(nrow):
            if fixed[k] == 0:
                nfree += 1
        if nfree > 0:
            idx = np.empty(nfree, dtype=np.int64)
            p = 0
            for k in range(nrow):
                if fixed[k] == 0:
                    idx[p] = k
                    p += 1
            for r in range(nfree):
                for s_ in range(r + 1):
                    chol[r, s_] = q[idx[r], idx[s_]]
                chol[r, r] += reg
            # Cholesky in place (lower).
            for r in range(nfree):
                s = chol[r, r]
                for t in range(r):
                    s -= chol[r, t] * chol[r, t]
                if s <= reg * 1e-3:
                    s = reg * 1e-3
                chol[r, r] = np.sqrt(s)
                for u in range(r + 1, nfree):
                    t2 = chol[u, r]
                    for t in range(r):
                        t2 -= chol[u, t] * chol[r, t]
                    chol[u, r] = t2 / chol[r, r]
            y = np.empty(nfree)
            for r in range(nfree):
                s = -g[idx[r]]
                for t in range(r):
                    s -= chol[r, t] * y[t]
                y[r] = s / chol[r, r]
            for r in range(nfree - 1, -1, -1):
                s = y[r]
                for t in range(r + 1, nfree):
                    s -= chol[t, r] * y[t]
                y[r] = s / chol[r, r]
            for k in range(nrow):
                d[k] = 0.0
            big = 0.0
            for r in range(nfree):
                d[idx[r]] = y[r]
                if abs(y[r]) > big:
                    big = abs(y[r])
            # Step to the reduced minimiser, or to the first bound on the way.
            alpha = 1.0
            block = -1
            for k in range(nrow):
                if d[k] > 0.0 and lam[k] + d[k] > hi[k]:
                    t = (hi[k] - lam[k]) / d[k]
                    if t < alpha:
                        alpha, block = t, k
                elif d[k] < 0.0 and lam[k] + d[k] < lo[k]:
                    t = (lo[k] - lam[k]) / d[k]
                    if t < alpha:
                        alpha, block = t, k
            if big > 0.0:
                for k in range(nrow):
                    lam[k] += alpha * d[k]
            if block >= 0:
                if d[block] > 0.0:
                    lam[block] = hi[block]
                    fixed[block] = 1
                else:
                    lam[block] = lo[block]
                    fixed[block] = -1
                continue
            for k in range(nrow):
                s = -c[k]
                for m in range(nrow):
                    s += q[k, m] * lam[m]
                g[k] = s
        # At the reduced minimiser: free the fixed variable whose gradient is most wrong.
        worst, which = 0.0, -1
        for k in range(nrow):
            scale = 1e-12 * (1.0 + abs(c[k]))
            if fixed[k] == -1 and g[k] < -scale and -g[k] > worst:
                worst, which = -g[k], k
            elif fixed[k] == 1 and g[k] > scale and g[k] > worst:
                worst, which = g[k], k
        if which < 0:
            return it
        fixed[which] = 0
    return -1


@njit(cache=True, nogil=True)
def solve(x0, w, lo, hi, a, b, mu, lam, x, max_iter=100):
    """Solve the module's problem.

    Args:
        x0: (n,) the point to project (the nominal command).
        w: (n,) positive weights of the squared distance.
        lo: (n,) lower box bounds.
        hi: (n,) upper box bounds, ``lo <= hi``.
        a: (m, n) row normals.
        b: (m,) row bounds (``a . x >= b``).
        mu: (m,) the rows' penalties (> 0): the largest multiplier each may take.
        lam: (m,) the rows' multipliers: the warm start in, the solution's out.
        x: (n,) filled with the solution.
        max_iter: Active-set iterations at most (each dual solve).

    Returns:
        ``(status, iterations)``: :data:`OK` or :data:`MAX_ITER`.
    """
    n = x0.shape[0]
    m = a.shape[0]
    cap = m + 2 * n
    rows = np.zeros((cap, n))
    rb = np.empty(cap)
    rlo = np.zeros(cap)
    rhi = np.empty(cap)
    rl = np.zeros(cap)
    has_lo = np.zeros(n, dtype=np.bool_)  # the joint's lower box row is in
    has_hi = np.zeros(n, dtype=np.bool_)
    for k in range(m):
        for i in range(n):
            rows[k, i] = a[k, i]
        rb[k] = b[k]
        rhi[k] = mu[k]
        v = lam[k]
        rl[k] = 0.0 if v < 0.0 else (mu[k] if v > mu[k] else v)
    nrow = m
    winv = np.empty(n)
    for i in range(n):
        winv[i] = 1.0 / w[i]
    q = np.empty((cap, cap))
    c = np.empty(cap)
    fixed = np.zeros(cap, dtype=np.int64)
    g = np.empty(cap)
    d = np.empty(cap)
    chol = np.empty((cap, cap))
    total = 0
    status = OK
    built = 0
    for _ in range(2 * n + 2):
        # Q and c of the rows added since the last round.
        for k in range(built, nrow):
            s = 0.0
            for i in range(n):
                s += rows[k, i] * x0[i]
            c[k] = rb[k] - s
            for r in range(k + 1):
                s = 0.0
                for i in range(n):
                    s += rows[k, i] * winv[i] * rows[r, i]
                q[k, r] = s
                q[r, k] = s
        built = nrow
        it = _bqp(q, c, rlo, rhi, rl, nrow, fixed, g, d, chol, max_iter)
        if it < 0:
            status = MAX_ITER
            total += max_iter
        else:
            total += it
        for i in range(n):
            s = x0[i]
            for k in range(nrow):
                s += winv[i] * rows[k, i] * rl[k]
            x[i] = s
        added = False
        for i in range(n):
            below = x[i] < lo[i] - 1e-12 * (1.0 + abs(lo[i]))
            above = x[i] > hi[i] + 1e-12 * (1.0 + abs(hi[i]))
            if (below and not has_lo[i]) or (above and not has_hi[i]):
                for j in range(n):
                    rows[nrow, j] = 0.0
                rows[nrow, i] = -1.0 if above else 1.0
                rb[nrow] = -hi[i] if above else lo[i]
                rlo[nrow] = 0.0
                rhi[nrow] = HARD
                rl[nrow] = 0.0
                if above:
                    has_hi[i] = True
                else:
                    has_lo[i] = True
                nrow += 1
                added = True
        if not added:
            break
    for i in range(n):  # rounding: the box is hard
        if x[i] < lo[i]:
            x[i] = lo[i]
        elif x[i] > hi[i]:
            x[i] = hi[i]
    for k in range(m):
        lam[k] = rl[k]
    return status, total


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [solve]


def warm_up() -> None:
    """Compile (or load) the solver once, outside any timing."""
    n, m = 2, 1
    x = np.empty(n)
    solve(np.zeros(n), np.ones(n), -np.ones(n), np.ones(n), np.ones((m, n)), np.ones(m),
          np.full(m, 10.0), np.zeros(m), x)
