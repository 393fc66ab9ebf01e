"""The damped Newton step ``(H + lambda I)^-1 g`` (eq. 2) and its damping rule.

Damping rule. Let mu_min and mu_max be the extreme eigenvalues of H restricted to the
space its task Jacobians span (the only space g lives in). Then

    lambda = shift * max(0, -mu_min) + floor * max(mu_max, 0) + tiny

- With H positive definite, lambda is a relative floor: the step is Newton's.
- With H indefinite (near an obstacle the repulsion's tangential curvature
  ``u' kappa`` is negative), the most negative direction ends with curvature
  ``(shift - 1) |mu_min|`` > 0 rather than a vanishing one. Shifting by exactly
  ``|mu_min|`` would make ``H + lambda I`` nearly singular there and send the whole
  step along that one direction; ``shift = 2`` mirrors it to ``+|mu_min|``, the
  magnitude of curvature H really has there.

This is the paper's damped-least-squares rule (lambda grows as the minimum singular
value of H falls) written for a symmetric, possibly indefinite matrix: for symmetric H
the singular values are |mu|, and damping by the smallest |mu| alone cannot tell a
small positive curvature (where no damping is needed) from a negative one (where
``H + lambda I`` would not be positive definite). Using the signed eigenvalue fixes both.

Cost. H = B^T (D B) has rank at most K, the number of active task rows. When K < nq,
with ``B^T = Q R``, ``H = Q (R D R^T) Q^T`` and g lies in range(Q), so the step needs only
the K x K eigenproblem of ``S = R (D B) Q``: O(nq K^2) instead of O(nq^3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from newtonapf.assembly import Model
from newtonapf.errors import InputError


@dataclass(frozen=True)
class Damping:
    """Parameters of the damping rule above.

    Attributes:
        shift: Multiple of ``max(0, -mu_min)`` added; > 1 keeps ``H + lambda I`` positive
            definite with margin.
        floor: Relative floor, as a fraction of ``mu_max``.
    """

    shift: float = 2.0
    floor: float = 1e-6
    absolute: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.shift) and self.shift > 1.0):
            raise InputError("solver.damping_shift", f"must be > 1, got {self.shift}")
        if not (np.isfinite(self.floor) and self.floor > 0):
            raise InputError("solver.damping_floor", f"must be > 0, got {self.floor}")

    def __call__(self, mu_min: float, mu_max: float) -> float:
        """Lambda for a spectrum with extremes ``mu_min <= mu_max``."""
        scale = max(mu_max, -mu_min, 0.0)
        return (
            self.shift * max(0.0, -mu_min) + self.floor * max(mu_max, 0.0) + self.absolute
            + 1e-12 * scale + 1e-300
        )


@dataclass(frozen=True)
class NewtonStep:
    """A damped Newton step.

    Attributes:
        dq: (nq,) the step ``-(H + lambda I)^-1 g`` [rad].
        damping: The lambda used.
        mu_min: Smallest eigenvalue of H on the span of g's task rows.
        mu_max: Largest eigenvalue there.
    """

    dq: np.ndarray
    damping: float
    mu_min: float
    mu_max: float


def _eigh(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, v, info = lapack.dsyevd(s, compute_v=1, lower=1)
    if info != 0:  # pragma: no cover - LAPACK failure on a finite symmetric matrix
        w, v = np.linalg.eigh(s)
    return w, v


def newton_step(model: Model, damping: Damping) -> NewtonStep:
    """The damped Newton step for ``model``, with lambda from :class:`Damping`.

    Uses the K x K reduced eigenproblem when H is factored and K < nq, the dense one
    otherwise (always with the curvature term).
    """
    g = model.g
    nq = g.shape[0]
    b = model.rows
    k = b.shape[0]
    if not np.any(g):
        return NewtonStep(np.zeros(nq), 0.0, 0.0, 0.0)
    if model.curvature is None and k < nq:
        q, r = np.linalg.qr(b.T)  # (nq, K), (K, K)
        s = r @ (model.drows @ q)
        s = 0.5 * (s + s.T)
        w, v = _eigh(s)
        lam = damping(float(w[0]), float(w[-1]))
        coef = (v.T @ (q.T @ g)) / (w + lam)
        dq = -(q @ (v @ coef))
    else:
        w, v = _eigh(model.hessian)
        lam = damping(float(w[0]), float(w[-1]))
        dq = -(v @ ((v.T @ g) / (w + lam)))
    return NewtonStep(dq, lam, float(w[0]), float(w[-1]))
