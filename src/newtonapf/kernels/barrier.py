"""The four repulsion profiles of :mod:`newtonapf.fields.barrier`, compiled.

A barrier is packed as four numbers ``(profile id, rho0, rho1, gain)``; the formulas
are those of :meth:`newtonapf.fields.barrier.Barrier._from_excess`, term for term.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.fields.barrier import PROFILES, Barrier

PAPER, PAPER_C1, KHATIB, PAPER_C2 = (
    PROFILES.index(p) for p in ("paper", "paper_c1", "khatib", "paper_c2")
)


def pack(barrier: Barrier) -> np.ndarray:
    """(4,) ``(profile id, rho0, rho1, gain)`` of a barrier."""
    return np.array(
        [PROFILES.index(barrier.profile), barrier.rho0, barrier.rho1, barrier.gain], dtype=float
    )


@njit(cache=True, nogil=True)
def derivatives(b: np.ndarray, rho: float) -> tuple[float, float, float]:
    """(u, du/drho, d2u/drho2) at ``rho`` for a packed barrier ``b`` (4,).

    Inside the forbidden zone (``rho <= rho0``) u is +inf and the slopes NaN, as in the
    reference.
    """
    profile, rho0, rho1, k = int(b[0]), b[1], b[2], b[3]
    x = rho - rho0
    if x <= 0.0:
        return np.inf, np.nan, np.nan
    c = 1.0 / (rho1 - rho0)
    inv = 1.0 / x
    inv2 = inv * inv
    if profile == KHATIB:
        a = inv - c
        return 0.5 * k * a * a, -k * a * inv2, k * inv2 * inv * (inv + 2.0 * a)
    u = k * (inv - c)
    du = -k * inv2
    d2u = 2.0 * k * inv2 * inv
    if profile == PAPER_C1:
        u = u + (k * c * c) * (rho - rho1)
        du = du + k * c * c
    elif profile == PAPER_C2:
        y = rho - rho1
        c3 = k * c * c * c
        u = u + (k * c * c) * y - c3 * y * y
        du = du + k * c * c - 2.0 * c3 * y
        d2u = d2u - 2.0 * c3
    return u, du, d2u


@njit(cache=True, nogil=True)
def value(b: np.ndarray, rho: float) -> float:
    """u(rho): 0 at or beyond rho1, +inf at or inside rho0."""
    if rho >= b[2]:
        return 0.0
    return derivatives(b, rho)[0]
