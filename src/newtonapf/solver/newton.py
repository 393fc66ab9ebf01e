"""The damped Newton step ``(H + lambda I)^-1 g`` (eq. 2) and its damping rule.

Where g lives. H = sum J^T (hess u) J is a sum over the active task rows B (K x nq),
H = B^T (D B), and g = B^T (grad u) lies in range(B^T). Directions outside that span
change no active potential, and the step never moves along them. Every statement about
"the spectrum of H" below means H restricted to that span: the K x K matrix S below.
Its eigenvalues are mu_1 <= ... <= mu_K.

Damping rule. With ``scale`` the trace of the goal fields' joint-space Hessian
(``k_att |J_ee|_F^2`` for a position goal), the curvature scale of the task,

    lambda = shift * max(0, -mu_1)                                   (definiteness)
           + lambda_max * scale * (1 - (sigma_min / eps)^2)  if sigma_min < eps  (DLS)
           + floor * scale,

with ``sigma_min = min |mu_i|`` and ``eps = epsilon * scale``.

- Definiteness. Near an obstacle the repulsion's tangential curvature
  ``u' kappa < 0`` makes H indefinite. Shifting by exactly ``-mu_1`` would leave
  ``H + lambda I`` nearly singular, and the step would run along that single
  negative-curvature direction. ``shift = 2`` mirrors it to ``+|mu_1|``, the magnitude
  of the curvature that H really has there.
- DLS. This is the paper's rule (its ref. [26], damped least squares): damping that
  grows as the smallest singular value of H falls below a threshold. For symmetric H
  the singular values are |mu|. Taken over all of R^nq, the smallest singular value of
  H is always 0 for a redundant arm (rank H <= K < nq), and the rule would reduce to a
  constant lambda_max. Taken over the span of g it measures what it should: how close
  the task is to a singular configuration, for example the stretched start pose.
  Thresholds are relative to ``scale``, so nothing depends on units or gains.
- Which policy uses what: see :func:`newtonapf.solver.run.default_damping`. The
  paper's fixed normalised step keeps the DLS term; the safeguarded step, which gets
  its globalisation from the line search, sets ``lambda_max = 0``, so near the goal
  it is plain Newton and converges fast.

Cost. When the DLS term is off (``lambda_max = 0``) the rule gives ``floor * scale``
whenever H is positive definite. A Cholesky factorisation of ``H + floor * scale * I``
tests that in O(nq^3 / 3) and also solves the step. Only when it fails (H indefinite)
is the spectrum computed; the shift term it leaves out is then below
``2 * floor * scale``. The spectrum is that of ``S = Q^T H Q = (B Q)^T (D B Q)``, with
Q an orthonormal basis of range(B^T) from a rank-revealing (pivoted) QR: r x r with
r = rank B <= min(K, nq), and g lies in range(Q), so the step is ``-Q (S + lambda I)^-1
Q^T g``. When K >= nq the rows nearly always span all joints, so the dense nq x nq
spectrum is used unless it has an eigenvalue below 1e-10 of its largest (then the
basis decides). With the curvature term, which couples every joint, it is dense. Up to
32 joints, one dense eigendecomposition does it all: eigenvectors with ``|B v|`` below
1e-10 of the largest are the directions outside the span, and are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from newtonapf.assembly import Model
from newtonapf.errors import InputError


@dataclass(frozen=True)
class Damping:
    """Parameters of the damping rule in the module docstring.

    Thresholds are relative to ``scale``, the trace of the goal fields' joint-space
    Hessian, so the rule has no units and needs no tuning per robot or per gain.

    Attributes:
        shift: Multiple of ``max(0, -mu_min)`` added; > 1 keeps ``H + lambda I``
            positive definite with margin.
        epsilon: Singular-value threshold, as a fraction of ``scale``.
        lambda_max: Damping at a singular H, as a fraction of ``scale``.
        floor: Damping always added, as a fraction of ``scale``.
    """

    shift: float = 2.0
    epsilon: float = 0.1
    lambda_max: float = 0.1
    floor: float = 1e-9

    def __post_init__(self) -> None:
        if not (np.isfinite(self.shift) and self.shift > 1.0):
            raise InputError("solver.damping.shift", f"must be > 1, got {self.shift}")
        for key in ("epsilon", "lambda_max", "floor"):
            v = getattr(self, key)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"solver.damping.{key}", f"must be a finite number >= 0, got {v}")
        if self.floor <= 0:
            raise InputError("solver.damping.floor", f"must be > 0, got {self.floor}")

    def __call__(self, eigenvalues: np.ndarray, scale: float) -> float:
        """Lambda for H's eigenvalues on the span of the task rows (ascending), and scale."""
        mu_min = float(eigenvalues[0])
        sigma_min = float(np.min(np.abs(eigenvalues)))
        eps = self.epsilon * scale
        lam = self.floor * scale + self.shift * max(0.0, -mu_min)
        if sigma_min < eps:
            lam += self.lambda_max * scale * (1.0 - (sigma_min / eps) ** 2)
        return lam


@dataclass(frozen=True)
class NewtonStep:
    """A damped Newton step.

    Attributes:
        dq: (nq,) the step ``-(H + lambda I)^-1 g`` [rad].
        damping: The lambda used.
        mu_min: Smallest eigenvalue of H on the span of g's task rows; None when the
            Cholesky test showed H positive definite and no spectrum was needed.
        mu_max: Largest eigenvalue there, or None likewise.
    """

    dq: np.ndarray
    damping: float
    mu_min: float | None
    mu_max: float | None


def _eigvalsh(s: np.ndarray) -> np.ndarray:
    """Ascending eigenvalues of a symmetric matrix (no vectors: cheaper)."""
    w, _, info = lapack.dsyevd(s, compute_v=0, lower=1)
    if info != 0:  # pragma: no cover - LAPACK failure on a finite symmetric matrix
        w = np.linalg.eigvalsh(s)
    return w


_RANK_TOL = 1e-10
"""Task-row directions whose R diagonal is below this fraction of the largest are
taken as dependent (they carry no component of g)."""


_SMALL = 32
"""Up to this many joints the spectrum comes from one dense eigendecomposition."""


def _eigh(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ascending eigenvalues and eigenvectors of a symmetric matrix."""
    w, v, info = lapack.dsyevd(s, compute_v=1, lower=1)
    if info != 0:  # pragma: no cover - LAPACK failure on a finite symmetric matrix
        w, v = np.linalg.eigh(s)
    return w, v


def _span_basis(b: np.ndarray) -> np.ndarray:
    """(nq, r) orthonormal basis of the span of the rows of ``b`` (K, nq)."""
    a = np.array(b.T, order="F")
    qr, _, tau, _, _ = lapack.dgeqp3(a)
    k = min(a.shape)
    d = np.abs(np.diag(qr[:k, :k]))
    rank = int(np.count_nonzero(d > _RANK_TOL * d[0])) if d.size and d[0] > 0 else 0
    q, _, _ = lapack.dorgqr(qr[:, :k], tau[:k])
    return q[:, : max(rank, 1)]


def _spd_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """``a^-1 b`` by Cholesky (a is overwritten), or None if a is not positive definite."""
    c, info = lapack.dpotrf(a, lower=0, clean=0, overwrite_a=1)
    if info != 0:
        return None
    x, _ = lapack.dpotrs(c, b, lower=0)
    return x


def newton_step(model: Model, damping: Damping, extra: float = 0.0) -> NewtonStep:
    """The damped Newton step for ``model``, with lambda from :class:`Damping`.

    ``extra`` [same units as lambda] is added to the rule's lambda; the safeguarded
    policy uses it for its Levenberg-Marquardt adaptation.

    The spectrum is computed only when the rule needs it, on the span of the task rows
    (dense, over all joints, with the curvature term); the solve itself is a Cholesky
    factorisation of a matrix that the rule has made positive definite.
    """
    g = model.g
    nq = g.shape[0]
    b = model.rows
    k = b.shape[0]
    if not np.any(g):
        return NewtonStep(np.zeros(nq), 0.0, 0.0, 0.0)
    diag = np.diag_indices(nq)
    if damping.lambda_max == 0.0:
        lam = damping.floor * model.scale + extra
        h = model.hessian
        h[diag] += lam
        x = _spd_solve(h, g)
        if x is not None:
            return NewtonStep(-x, lam, None, None)
    if nq <= _SMALL:
        # One symmetric eigendecomposition gives the spectrum and the step. Eigenvectors
        # the task rows do not see (|B v| ~ 0) are directions g has no component along:
        # they are dropped, so only the span of the rows is seen by the rule.
        h = model.hessian
        w, v = _eigh(h)
        if model.curvature is None:
            seen = np.sqrt(np.einsum("kn,kn->n", b @ v, b @ v))
            keep = seen > _RANK_TOL * max(float(seen.max()), 1e-300)
            w, v = w[keep], v[:, keep]
        lam = damping(w, model.scale) + extra
        dq = -(v @ ((v.T @ g) / (w + lam)))
        return NewtonStep(dq, lam, float(w[0]), float(w[-1]))
    w = h = None
    if model.curvature is not None or k >= nq:
        h = model.hessian
        w = _eigvalsh(h)
        # With K >= nq the rows nearly always span every joint, and the dense spectrum
        # is the one on the span. A tiny eigenvalue means dependent rows or a nearly
        # singular task; only the rank-revealing basis below tells which.
        tiny = np.min(np.abs(w)) <= _RANK_TOL * np.max(np.abs(w))
        if model.curvature is None and tiny:
            w = h = None
    if h is None:
        # Spectrum on the span of the task rows, in an orthonormal basis of it found by
        # a rank-revealing QR: dependent rows add no direction, a nearly singular task
        # direction stays in (its tiny eigenvalue is what the DLS term must see).
        qb = _span_basis(b)
        bq = b @ qb
        s = bq.T @ (model.drows @ qb)
        s = 0.5 * (s + s.T)
        w = _eigvalsh(s)
        lam = damping(w, model.scale) + extra
        s[np.diag_indices(s.shape[0])] += lam
        x = _spd_solve(s, qb.T @ g)
        dq = None if x is None else -(qb @ x)
    else:
        lam = damping(w, model.scale) + extra
        h[diag] += lam
        x = _spd_solve(h, g)
        dq = None if x is None else -x
    if x is None:  # pragma: no cover - the rule makes the matrix positive definite
        raise FloatingPointError("damped Hessian is not positive definite")
    return NewtonStep(dq, lam, float(w[0]), float(w[-1]))
