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

Cost, and where the spectrum is computed. Only the ``paper`` policy's DLS term needs
eigenvalues (sigma_min); the safeguarded policy (``lambda_max = 0``) needs only the
definiteness term, and gets it from Cholesky factorisations, with no eigendecomposition
(below).

- ``lambda_max > 0`` (the paper's DLS rule): the spectrum on the span of the task rows.
  It is that of ``S = Q^T H Q = (B Q)^T (D B Q)``, with Q an orthonormal basis of
  range(B^T) from a rank-revealing (pivoted) QR: r x r with r = rank B <= min(K, nq),
  and g lies in range(Q), so the step is ``-Q (S + lambda I)^-1 Q^T g``. When K >= nq
  the rows nearly always span all joints, so the dense nq x nq spectrum is used unless
  it has an eigenvalue below 1e-10 of its largest (then the basis decides). With the
  curvature term, which couples every joint, it is dense. Up to 32 joints, one dense
  eigendecomposition does it all: eigenvectors with ``|B v|`` below 1e-10 of the
  largest are the directions outside the span, and are dropped. That dense path runs
  compiled (:func:`newtonapf.kernels.dls.dls_step`, the same LAPACK ``dsyevd``) when
  ``NEWTONAPF_KERNELS`` is ``numba``; above 32 joints the NumPy/LAPACK code below runs
  whichever backend is selected.
- ``lambda_max = 0`` (safeguarded): the rule is ``lambda = lambda_0 + shift * t`` with
  ``lambda_0 = floor * scale + extra`` and ``t`` an estimate of ``max(0, -mu_1)`` from
  above. Since H vanishes outside range(B^T), its negative eigenvalues are those on the
  span, so ``-mu_1`` is the dense one (with the curvature term it is dense anyway).

Definiteness search (``lambda_max = 0``), at most a few O(nq^3 / 3) factorisations:

1. Cholesky of ``H + lambda_0 I``. If it succeeds, ``t = 0`` and that factor solves the
   step: ``lambda = lambda_0``, as the rule gives whenever ``mu_1 > -lambda_0``.
2. Otherwise ``t* = -mu_1 >= lambda_0``, and the failed pivot exposes a direction x
   with ``x^T (H + lambda_0 I) x <= 0`` (``x = (-A11^-1 a, 1, 0, ...)`` from the leading
   factored block). Its Rayleigh quotient, improved by Lanczos on H from x
   (``LANCZOS_STEPS`` steps, full reorthogonalisation; the smallest Ritz value of the
   tridiagonal comes from Sturm-count bisection), gives ``lo = max(lambda_0, -theta)
   <= t*``: every Rayleigh quotient is >= mu_1. Gershgorin gives
   ``hi = max_i (sum_(j != i) |h_ij| - h_ii) >= t*``.
3. While ``hi > RATIO * lo`` (RATIO = 1.1), factor ``H + c I``, at
   ``c = min(FIRST_TRIAL * lo, sqrt(lo hi))`` (FIRST_TRIAL = 1.001) on the first trial,
   ``c = min(RATIO * lo, sqrt(lo hi))`` on the second and ``c = sqrt(lo hi)`` after
   that: success proves ``t* < c``, so ``hi = c``; failure proves ``t* >= c``, so
   ``lo = c``, or more if the failed pivot's direction has a lower Rayleigh quotient.
4. ``t = hi``, and ``H + lambda I`` is factored once more to solve the step.

So ``t* <= t <= RATIO * t*``: lambda is the exact rule ``shift * max(0, -mu_1)`` up to
a factor in [1, 1.1] on the shift term, never below it, so ``H + lambda I`` keeps the
margin ``lambda - |mu_1| >= (shift - 1) |mu_1|``. In practice 20 Lanczos steps pin
``-mu_1`` far closer than 0.1% (on 120 planar and synthetic Hessians up to nq = 200,
always), the first trial succeeds, and the search costs three factorisations in all
with ``t <= 1.001 t*``. (The loop stops after ``MAX_TRIALS`` trials; t is then a proven
upper bound that may be looser.) The constants live in :mod:`newtonapf.kernels.linalg`,
which runs the same rule compiled when ``NEWTONAPF_KERNELS`` is ``numba`` (the default);
the NumPy code here is the reference, and the two agree step for step: the same LAPACK
``dpotrf`` decides every trial, on matrices equal to rounding, and lambda agrees to
rounding. The
solves differ in rounding only; where ``H + lambda I`` is ill-conditioned (a singular H
damped by the floor alone has condition ~1 / floor) that difference is ~eps / floor
relative along H's null directions, which change no active potential.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigvalsh_tridiagonal, lapack, solve_triangular

from newtonapf import kernels
from newtonapf.assembly import Model
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kernels.dls import DENSE_JOINTS, dls_step
from newtonapf.kernels.linalg import (
    FIRST_TRIAL,
    LANCZOS_STEPS,
    MAX_TRIALS,
    RATIO,
    safeguarded_step,
)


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
        mu_min: Smallest eigenvalue of H on the span of g's task rows; None when no
            spectrum was computed (the safeguarded rule never computes one).
        mu_max: Largest eigenvalue there, or None likewise.
        bracket: ``(lo, hi)`` with ``lo <= -mu_min <= hi``, from the definiteness search
            of the safeguarded rule; None when it did not run (``H + lambda_0 I`` was
            positive definite, or the spectrum was computed).
        factorizations: Cholesky factorisations of an nq x nq matrix that the
            definiteness search made, the solve included (0 on the spectral path).
    """

    dq: np.ndarray
    damping: float
    mu_min: float | None
    mu_max: float | None
    bracket: tuple[float, float] | None = None
    factorizations: int = 0


def _eigvalsh(s: np.ndarray) -> np.ndarray:
    """Ascending eigenvalues of a symmetric matrix (no vectors: cheaper)."""
    w, _, info = lapack.dsyevd(s, compute_v=0, lower=1)
    if info != 0:  # pragma: no cover - LAPACK failure on a finite symmetric matrix
        w = np.linalg.eigvalsh(s)
    return w


_RANK_TOL = 1e-10
"""Task-row directions whose R diagonal is below this fraction of the largest are
taken as dependent (they carry no component of g)."""


_SMALL = DENSE_JOINTS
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


def _pivot_direction(h: np.ndarray, u: np.ndarray, info: int) -> tuple[np.ndarray, float]:
    """(unit x, x^T h x) of the direction a failed Cholesky of ``h + c I`` exposes.

    ``u`` is LAPACK's partial upper factor, valid on the leading ``info - 1`` block:
    ``U11^T U11 = A11``, and with ``a`` the column above the failing pivot,
    ``x = (-A11^-1 a, 1, 0, ...)`` has ``x^T (h + c I) x`` equal to that pivot, <= 0.
    """
    n = h.shape[0]
    j = info - 1
    x = np.zeros(n)
    if j > 0:
        u11 = u[:j, :j]
        y = solve_triangular(u11, h[:j, j], trans="T", lower=False, check_finite=False)
        x[:j] = -solve_triangular(u11, y, lower=False, check_finite=False)
    x[j] = 1.0
    x /= np.sqrt(x @ x)
    return x, float(x @ (h @ x))


def _lanczos_min(h: np.ndarray, x: np.ndarray, steps: int, hnorm: float) -> float:
    """Smallest Ritz value of h on the Krylov space of x (>= its smallest eigenvalue).

    Full reorthogonalisation (two Gram-Schmidt passes); stops early on an invariant
    subspace. The tridiagonal's smallest eigenvalue is found by bisection (LAPACK dstebz).
    """
    n = h.shape[0]
    k = min(steps, n)
    q = np.zeros((k, n))
    alpha = np.zeros(k)
    beta = np.zeros(k)
    q[0] = x / np.sqrt(x @ x)
    m = 0
    for j in range(k):
        m = j + 1
        w = h @ q[j]
        alpha[j] = q[j] @ w
        for _ in range(2):
            w -= (q[:m] @ w) @ q[:m]
        b = float(np.sqrt(w @ w))
        if j == k - 1 or b <= 1e-13 * hnorm:
            break
        beta[j] = b
        q[j + 1] = w / b
    if m == 1:
        return float(alpha[0])
    return float(
        eigvalsh_tridiagonal(alpha[:m], beta[: m - 1], select="i", select_range=(0, 0))[0]
    )


def _definite_step(
    h: np.ndarray, g: np.ndarray, lam0: float, shift: float
) -> tuple[np.ndarray, float, tuple[float, float] | None, int]:
    """The safeguarded rule (module docstring): (dq, lambda, bracket, factorisations)."""
    if not (np.all(np.isfinite(h)) and np.all(np.isfinite(g))):
        raise FloatingPointError("the Hessian or gradient is not finite")
    n = h.shape[0]
    diag = np.diag_indices(n)

    def factor(c: float) -> tuple[np.ndarray, int]:
        a = h.copy()
        a[diag] += c
        u, info = lapack.dpotrf(a, lower=0, clean=0, overwrite_a=1)
        return u, int(info)

    u, info = factor(lam0)
    if info == 0:
        x, _ = lapack.dpotrs(u, -g, lower=0)
        return x, lam0, None, 1
    nfact = 1
    x, rq = _pivot_direction(h, u, info)
    lo = max(lam0, -rq)
    absh = np.abs(h)
    hi = float(np.max(absh.sum(axis=1) - np.diag(absh) - np.diag(h)))
    hnorm = float(np.max(absh.sum(axis=1)))
    lo = max(lo, -_lanczos_min(h, x, LANCZOS_STEPS, hnorm))
    hi = max(hi, lo)
    trials = 0
    while hi > RATIO * lo and trials < MAX_TRIALS:
        if trials == 0:
            c = min(FIRST_TRIAL * lo, float(np.sqrt(lo * hi)))
        elif trials == 1:
            c = min(RATIO * lo, float(np.sqrt(lo * hi)))
        else:
            c = float(np.sqrt(lo * hi))
        trials += 1
        u, info = factor(c)
        nfact += 1
        if info == 0:
            hi = c
        else:
            lo = max(lo, c, -_pivot_direction(h, u, info)[1])
    lam = lam0 + shift * hi
    u, info = factor(lam)
    nfact += 1
    if info != 0:  # pragma: no cover - lambda > -mu_min by construction
        raise FloatingPointError("damped Hessian is not positive definite")
    x, _ = lapack.dpotrs(u, -g, lower=0)
    return x, lam, (lo, hi), nfact


def _compiled_step(
    h: np.ndarray, g: np.ndarray, lam0: float, shift: float
) -> tuple[np.ndarray, float, tuple[float, float] | None, int]:
    """:func:`_definite_step` through :func:`newtonapf.kernels.linalg.safeguarded_step`."""
    dq = np.empty(g.shape[0])
    # Fresh, writable, C-ordered float64 arrays: the one signature the cache holds (a
    # read-only or strided array would make numba compile another specialisation).
    lam, lo, hi, nfact, ok = safeguarded_step(
        np.array(h, dtype=float, order="C"), np.array(g, dtype=float, order="C"),
        float(lam0), float(shift), dq,
    )
    if not ok:  # a non-finite h or g (or, in theory, a failed final factorisation)
        raise FloatingPointError("the Hessian is not finite or not positive definite")
    return dq, lam, (None if nfact == 1 else (lo, hi)), nfact


def _compiled_dls(model: Model, damping: Damping, extra: float) -> NewtonStep | None:
    """The dense spectral step through :func:`newtonapf.kernels.dls.dls_step`.

    None when the kernel declines (a non-finite H or g, or no eigenvector seen by the
    rows): the NumPy path then decides, and raises what it raises.
    """
    dq = np.empty(model.g.shape[0])
    # Fresh, writable, C-ordered float64 arrays: the one signature the cache holds.
    lam, mu_min, mu_max, ok = dls_step(
        np.array(model.hessian, dtype=float, order="C"),
        np.array(model.rows, dtype=float, order="C"),
        np.array(model.g, dtype=float, order="C"),
        float(model.scale), float(damping.shift), float(damping.epsilon),
        float(damping.lambda_max), float(damping.floor), float(extra),
        model.curvature is None, dq,
    )
    if not ok:
        return None
    return NewtonStep(dq, lam, mu_min, mu_max)


def _spd_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """``a^-1 b`` by Cholesky (a is overwritten), or None if a is not positive definite."""
    c, info = lapack.dpotrf(a, lower=0, clean=0, overwrite_a=1)
    if info != 0:
        return None
    x, _ = lapack.dpotrs(c, b, lower=0)
    return x


def newton_step(
    model: Model, damping: Damping, extra: float = 0.0, backend: str | None = None
) -> NewtonStep:
    """The damped Newton step for ``model``, with lambda from :class:`Damping`.

    ``extra`` [same units as lambda] is added to the rule's lambda; the safeguarded
    policy uses it for its Levenberg-Marquardt adaptation.

    With ``lambda_max = 0`` (safeguarded) lambda comes from the definiteness search of
    the module docstring, Cholesky factorisations only; otherwise from the spectrum on
    the span of the task rows (dense, over all joints, with the curvature term). The
    solve itself is a Cholesky factorisation of a matrix that the rule has made
    positive definite.

    Args:
        model: The local model; only ``hessian``, ``g``, ``rows``, ``drows``, ``scale``
            and ``curvature`` are used.
        damping: The rule's parameters.
        extra: Added to lambda [J/rad^2].
        backend: ``numba`` or ``numpy`` for the safeguarded rule and for the paper
            rule up to 32 joints; None reads ``NEWTONAPF_KERNELS``
            (:func:`newtonapf.kernels.backend_name`).
    """
    g = model.g
    nq = g.shape[0]
    b = model.rows
    k = b.shape[0]
    if not np.any(g):
        return NewtonStep(np.zeros(nq), 0.0, 0.0, 0.0)
    diag = np.diag_indices(nq)
    name = kernels.backend_name() if backend is None else backend
    if name not in kernels.BACKENDS:
        raise UnknownNameError("backend", name, kernels.BACKENDS)
    if damping.lambda_max == 0.0:
        lam0 = damping.floor * model.scale + extra
        solve = _compiled_step if name == "numba" else _definite_step
        dq, lam, bracket, nfact = solve(model.hessian, g, lam0, damping.shift)
        return NewtonStep(dq, lam, None, None, bracket, nfact)
    if nq <= _SMALL and name == "numba":
        step = _compiled_dls(model, damping, extra)
        if step is not None:
            return step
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
