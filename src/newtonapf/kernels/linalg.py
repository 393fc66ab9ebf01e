"""The safeguarded Newton direction, compiled: Cholesky tests and a Lanczos estimate.

This is the rule of :mod:`newtonapf.solver.newton` (its module docstring states it and
its guarantees) written as numba kernels, so that the compiled path gets the Newton
direction with no Python in between. :func:`newtonapf.solver.newton.newton_step`
dispatches here when ``NEWTONAPF_KERNELS`` selects numba; its NumPy code is the
reference these kernels are tested against, step for step.

Cholesky factorisations call LAPACK's ``dpotrf`` through numba's own LAPACK helper
(``numba_xxpotrf``, the routine behind numba's ``np.linalg.cholesky``), which reports
the failing pivot instead of raising, and which caches like any njit function. The
matrix is passed in C order and read as its transpose in Fortran order: for a symmetric
matrix that is the same matrix, and the factor is left in the lower triangle of the C
view, ``A = L L^T``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

_xxpotrf = types.ExternalFunction(
    "numba_xxpotrf",
    types.intc(types.char, types.char, types.intp, types.CPointer(types.float64), types.intp),
)

LANCZOS_STEPS = 20
"""Lanczos steps for the estimate of the smallest eigenvalue (or nq, if fewer)."""

FIRST_TRIAL = 1.001
"""The first shift tried is this multiple of the lower bound on ``-mu_min``."""

RATIO = 1.1
"""The search stops once its bracket on ``-mu_min`` is at most this wide (hi / lo)."""

MAX_TRIALS = 40
"""At most this many trial factorisations in the search (then the bound it has is used)."""

_BLAS_FROM = 64
"""From this size on, Lanczos' matrix-vector products go through BLAS."""

_BREAKDOWN = 1e-13
"""Lanczos stops when the new residual is below this fraction of ``|H|``."""


@njit(cache=True, nogil=True)
def cholesky_inplace(a):
    """Factor the symmetric (n, n) C-ordered ``a`` in place; 0 on success.

    On success the lower triangle holds L, ``a = L L^T`` (the strict upper triangle is
    left as it was). Otherwise the return is the 1-based index k of the first
    non-positive pivot, and rows/columns ``< k - 1`` hold the factor of the leading
    ``(k - 1) x (k - 1)`` block.
    """
    n = a.shape[0]
    if n == 0:
        return 0
    return _xxpotrf(ord("d"), ord("U"), n, a.ctypes, n)


@njit(cache=True, nogil=True)
def _shifted_copy(h, c, out):
    n = h.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = h[i, j]
        out[i, i] += c


@njit(cache=True, nogil=True)
def cholesky_solve(lower, b, out):
    """``out = (L L^T)^-1 b`` with L the lower triangle of ``lower`` (n, n)."""
    n = b.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= lower[i, k] * out[k]
        out[i] = s / lower[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= lower[k, i] * out[k]
        out[i] = s / lower[i, i]


@njit(cache=True, nogil=True)
def _rayleigh(h, x):
    """``x^T h x / x^T x``."""
    hx = h @ x
    return (x @ hx) / (x @ x)


@njit(cache=True, nogil=True)
def pivot_vector(h, c, lower, info, x):
    """The direction a failed factorisation of ``h + c I`` exposes, and its ``x^T h x``.

    With the leading block factored, ``L11 L11^T = A11``, and ``a`` the column above the
    failing pivot, ``x = (-A11^-1 a, 1, 0, ...)`` has ``x^T (h + c I) x`` equal to that
    pivot, which is <= 0; ``x`` is written normalised.
    """
    n = h.shape[0]
    j = info - 1
    y = np.empty(j)
    for i in range(j):
        s = h[i, j]
        for k in range(i):
            s -= lower[i, k] * y[k]
        y[i] = s / lower[i, i]
    for i in range(j - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, j):
            s -= lower[k, i] * y[k]
        y[i] = s / lower[i, i]
    for i in range(n):
        x[i] = 0.0
    for i in range(j):
        x[i] = -y[i]
    x[j] = 1.0
    x /= np.sqrt(x @ x)
    return _rayleigh(h, x)


@njit(cache=True, nogil=True)
def _sturm_count(alpha, beta, m, x):
    """Number of eigenvalues of the tridiagonal (alpha, beta) below x (LDL^T inertia)."""
    count = 0
    d = 1.0
    tiny = 1e-300
    for i in range(m):
        off = beta[i - 1] * beta[i - 1] / d if i > 0 else 0.0
        d = alpha[i] - x - off
        if d == 0.0:
            d = -tiny
        if d < 0.0:
            count += 1
    return count


@njit(cache=True, nogil=True)
def tridiagonal_min(alpha, beta, m):
    """Smallest eigenvalue of the m x m symmetric tridiagonal matrix, by bisection.

    Sturm counts on a Gershgorin interval, to full precision: no eigendecomposition.
    """
    lo = np.inf
    hi = -np.inf
    for i in range(m):
        r = (abs(beta[i - 1]) if i > 0 else 0.0) + (abs(beta[i]) if i < m - 1 else 0.0)
        lo = min(lo, alpha[i] - r)
        hi = max(hi, alpha[i] + r)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _sturm_count(alpha, beta, m, mid) >= 1:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 2.0 * 2.2e-16 * max(abs(lo), abs(hi)):
            break
    return 0.5 * (lo + hi)


@njit(cache=True, nogil=True)
def lanczos_min(h, x, steps, hnorm):
    """Smallest Ritz value of h on the Krylov space of x (>= the smallest eigenvalue).

    Lanczos with full reorthogonalisation (two Gram-Schmidt passes), ``min(steps, n)``
    steps, stopping early on an invariant subspace. Below ``_BLAS_FROM`` joints the
    products are plain loops (row-wise ``axpy``, h being symmetric), which beat the
    overhead of BLAS calls; from there on BLAS ``gemv``.
    """
    n = h.shape[0]
    k = min(steps, n)
    q = np.zeros((k, n))
    alpha = np.zeros(k)
    beta = np.zeros(k)
    w = np.empty(n)
    coef = np.empty(k)
    norm = np.sqrt(x @ x)
    for i in range(n):
        q[0, i] = x[i] / norm
    m = 0
    for j in range(k):
        m = j + 1
        qj = q[j]
        if n >= _BLAS_FROM:
            w[:] = h @ qj
        else:
            for i in range(n):
                w[i] = 0.0
            for r in range(n):  # w = h q_j as a sum of rows (h is symmetric)
                c = qj[r]
                hr = h[r]
                for i in range(n):
                    w[i] += hr[i] * c
        a = 0.0
        for i in range(n):
            a += qj[i] * w[i]
        alpha[j] = a
        for _ in range(2):
            if n >= _BLAS_FROM:
                coef[:m] = q[:m] @ w
                w -= coef[:m] @ q[:m]
                continue
            for p in range(m):
                c = 0.0
                qp = q[p]
                for i in range(n):
                    c += qp[i] * w[i]
                coef[p] = c
            for p in range(m):
                c = coef[p]
                qp = q[p]
                for i in range(n):
                    w[i] -= c * qp[i]
        b = 0.0
        for i in range(n):
            b += w[i] * w[i]
        b = np.sqrt(b)
        if j == k - 1 or b <= _BREAKDOWN * hnorm:
            break
        beta[j] = b
        for i in range(n):
            q[j + 1, i] = w[i] / b
    if m == 1:
        return alpha[0]
    return tridiagonal_min(alpha, beta, m)


@njit(cache=True, nogil=True)
def gershgorin_shift(h):
    """Gershgorin's shift that makes h positive semidefinite, and a bound on ``|h|``.

    Returns ``(max_i (sum_(j != i) |h_ij| - h_ii), max_i sum_j |h_ij|)``.
    """
    n = h.shape[0]
    shift = -np.inf
    norm = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += abs(h[i, j])
        shift = max(shift, s - abs(h[i, i]) - h[i, i])
        norm = max(norm, s)
    return shift, norm


@njit(cache=True, nogil=True)
def definite_shift(h, lam0, work, x):
    """The definiteness search of :mod:`newtonapf.solver.newton`.

    ``work`` (n, n) and ``x`` (n,) are scratch.

    Returns ``(searched, t, lo, hi, factorisations)``: when ``h + lam0 I`` is positive
    definite, ``searched`` is False and ``work`` holds its factor; otherwise
    ``lo <= -mu_min(h) <= hi = t``.
    """
    _shifted_copy(h, lam0, work)
    info = cholesky_inplace(work)
    if info == 0:
        return False, 0.0, 0.0, 0.0, 1
    nfact = 1
    lo = max(lam0, -pivot_vector(h, lam0, work, info, x))
    hi, hnorm = gershgorin_shift(h)
    lo = max(lo, -lanczos_min(h, x, LANCZOS_STEPS, hnorm))
    hi = max(hi, lo)
    trials = 0
    while hi > RATIO * lo and trials < MAX_TRIALS:
        if trials == 0:
            c = min(FIRST_TRIAL * lo, np.sqrt(lo * hi))
        elif trials == 1:
            c = min(RATIO * lo, np.sqrt(lo * hi))
        else:
            c = np.sqrt(lo * hi)
        trials += 1
        _shifted_copy(h, c, work)
        info = cholesky_inplace(work)
        nfact += 1
        if info == 0:
            hi = c
        else:
            lo = max(lo, c, -pivot_vector(h, c, work, info, x))
    return True, hi, lo, hi, nfact


@njit(cache=True, nogil=True)
def safeguarded_step(h, g, lam0, shift, dq):
    """Solve ``(h + lambda I) dq = -g`` with lambda from the definiteness rule.

    Args:
        h: (n, n) symmetric Hessian [J/rad^2]; not modified.
        g: (n,) gradient [J/rad].
        lam0: ``floor * scale + extra``, the damping when h + lam0 I is positive
            definite [J/rad^2].
        shift: The rule's multiple of the estimate of ``-mu_min``, > 1.
        dq: (n,) written with the step [rad].

    Returns:
        ``(lambda, lo, hi, factorisations, ok)``: lo and hi bracket ``-mu_min`` when a
        search ran (both 0 when h + lam0 I was positive definite); ok is False when h or
        g is not finite, or if the final factorisation failed (it cannot in exact
        arithmetic).
    """
    n = h.shape[0]
    for i in range(n):
        if not np.isfinite(g[i]):
            return np.nan, np.nan, np.nan, 0, False
        for j in range(n):
            if not np.isfinite(h[i, j]):
                return np.nan, np.nan, np.nan, 0, False
    work = np.empty((n, n))
    x = np.empty(n)
    searched, t, lo, hi, nfact = definite_shift(h, lam0, work, x)
    lam = lam0
    if searched:
        lam = lam0 + shift * t
        _shifted_copy(h, lam, work)
        nfact += 1
        if cholesky_inplace(work) != 0:
            return lam, lo, hi, nfact, False
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = -g[i]
    cholesky_solve(work, rhs, dq)
    return lam, lo, hi, nfact, True


def kernels() -> list:
    """The njit functions the Newton direction calls (for the compile notice)."""
    return [safeguarded_step]


def warm_up() -> None:
    """Compile (or load from the cache) the direction's kernels now, outside any timing.

    One call on a small indefinite matrix runs every piece: the failed factorisation,
    the pivot direction, Lanczos, the trial factorisations and the solve.
    """
    h = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.5], [0.0, 0.5, 3.0]])
    dq = np.empty(3)
    safeguarded_step(h, np.ones(3), 1e-9, 2.0, dq)
