"""The paper policy's damped-least-squares Newton step, compiled (issue 17 item 3).

The rule is :class:`newtonapf.solver.newton.Damping` on the spectrum of H restricted to
the span of the task rows, its dense form for up to :data:`DENSE_JOINTS` joints
(:func:`newtonapf.solver.newton.newton_step` states it): one symmetric
eigendecomposition ``H = V diag(w) V^T``; without the curvature term, the eigenvectors
the task rows do not see (``|B v|`` below ``1e-10`` of the largest) are dropped; then

    lambda = floor * scale + shift * max(0, -w_1)
           + lambda_max * scale * (1 - (sigma_min / eps)^2)  if sigma_min < eps
           + extra,

with ``sigma_min = min |w_i|`` and ``eps = epsilon * scale``, and the step
``dq = -V ((V^T g) / (w + lambda))``.

numba's ``np.linalg.eigh`` runs LAPACK's ``dsyevd`` on the lower triangle, the routine
and triangle the NumPy reference calls through SciPy, so the two paths agree to
rounding (tests/test_dls_kernel.py holds them to 1e-10).
"""

from __future__ import annotations

import numpy as np
from numba import njit

DENSE_JOINTS = 32
"""Up to this many joints the spectrum comes from one dense eigendecomposition (the
reference's :func:`newtonapf.solver.newton.newton_step` and this kernel alike)."""

RANK_TOL = 1e-10
"""Eigenvectors whose ``|B v|`` is below this fraction of the largest are dropped (the
value of :data:`newtonapf.solver.newton._RANK_TOL`)."""


@njit(cache=True, nogil=True)
def dls_step(h, b, g, scale, shift, epsilon, lambda_max, floor, extra, use_rows, dq):
    """The damped-least-squares step on the dense spectrum of ``h``.

    Args:
        h: (n, n) symmetric Hessian [J/rad^2]; not modified.
        b: (K, n) task rows B, read only when ``use_rows``.
        g: (n,) gradient [J/rad].
        scale: The curvature scale of the goal fields [J/rad^2].
        shift: ``Damping.shift``.
        epsilon: ``Damping.epsilon`` (fraction of ``scale``).
        lambda_max: ``Damping.lambda_max`` (fraction of ``scale``).
        floor: ``Damping.floor`` (fraction of ``scale``).
        extra: Added to lambda [J/rad^2].
        use_rows: Drop the eigenvectors the rows do not see (False with the curvature
            term, which couples every joint).
        dq: (n,) written with the step [rad].

    Returns:
        ``(lambda, mu_min, mu_max, ok)``; ok is False when h or g is not finite, the
        eigendecomposition failed, or no eigenvector is seen (then dq is not written).
    """
    n = h.shape[0]
    for i in range(n):
        if not np.isfinite(g[i]):
            return np.nan, np.nan, np.nan, False
        for j in range(n):
            if not np.isfinite(h[i, j]):
                return np.nan, np.nan, np.nan, False
    w, v = np.linalg.eigh(h)
    keep = np.ones(n, dtype=np.bool_)
    if use_rows:
        bv = b @ v
        seen = np.sqrt(np.sum(bv * bv, axis=0))
        top = max(np.max(seen), 1e-300)
        for i in range(n):
            keep[i] = seen[i] > RANK_TOL * top
    first = -1
    last = -1
    sigma_min = np.inf
    for i in range(n):
        if keep[i]:
            if first < 0:
                first = i
            last = i
            sigma_min = min(sigma_min, abs(w[i]))
    if first < 0:
        return np.nan, np.nan, np.nan, False
    mu_min = w[first]
    eps = epsilon * scale
    lam = floor * scale + shift * max(0.0, -mu_min)
    if sigma_min < eps:
        lam += lambda_max * scale * (1.0 - (sigma_min / eps) ** 2)
    lam += extra
    for j in range(n):
        dq[j] = 0.0
    for i in range(n):
        if not keep[i]:
            continue
        c = 0.0
        for j in range(n):
            c += v[j, i] * g[j]
        c /= w[i] + lam
        for j in range(n):
            dq[j] -= v[j, i] * c
    return lam, mu_min, w[last], True


def kernels() -> list:
    """The njit functions of the paper policy's direction (for the compile notice)."""
    return [dls_step]


def warm_up() -> None:
    """Compile (or load from the cache) :func:`dls_step` now, outside any timing."""
    h = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.5], [0.0, 0.5, 3.0]])
    b = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    dq = np.empty(3)
    dls_step(h, b, np.ones(3), 1.0, 2.0, 0.1, 0.2, 1e-9, 0.0, True, dq)
