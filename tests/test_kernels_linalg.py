"""The compiled pieces of the safeguarded Newton direction, each against NumPy/SciPy.

The whole rule is compared with the NumPy reference in ``tests/test_newton.py``; here
every building block is checked on its own, so that a failure names the piece.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from newtonapf.kernels.linalg import (
    RATIO,
    cholesky_inplace,
    cholesky_solve,
    definite_shift,
    gershgorin_shift,
    lanczos_min,
    pivot_vector,
    safeguarded_step,
    tridiagonal_min,
)


def random_sym(rng, n, shift=0.0):
    a = rng.normal(size=(n, n))
    return 0.5 * (a + a.T) + shift * np.eye(n)


def first_bad_minor(a):
    """1-based order of the first leading minor that is not positive definite (0: none)."""
    for k in range(1, a.shape[0] + 1):
        if np.linalg.eigvalsh(a[:k, :k])[0] <= 0:
            return k
    return 0


@pytest.mark.parametrize("n", (1, 2, 5, 30, 100))
def test_cholesky_factors_spd_matrices(n, rng):
    a = random_sym(rng, n, shift=n + 1.0)
    f = a.copy()
    assert cholesky_inplace(f) == 0
    np.testing.assert_allclose(np.tril(f), np.linalg.cholesky(a), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", (1, 3, 8, 40))
def test_cholesky_reports_first_failing_pivot(n, rng):
    for _ in range(5):
        a = random_sym(rng, n, shift=rng.uniform(-1, 2) * np.sqrt(n))
        f = a.copy()
        info = cholesky_inplace(f)
        assert info == first_bad_minor(a)
        if info > 1:  # the leading block is factored
            k = info - 1
            lead = np.tril(f[:k, :k])
            np.testing.assert_allclose(lead @ lead.T, a[:k, :k], rtol=1e-10, atol=1e-10)


def test_pivot_vector_exposes_non_positive_curvature(rng):
    for n in (1, 4, 25):
        for _ in range(5):
            h = random_sym(rng, n)
            c = float(rng.uniform(0, 0.5))
            f = h + c * np.eye(n)
            info = cholesky_inplace(f)
            if info == 0:
                continue
            x = np.empty(n)
            rq = pivot_vector(h, c, f, info, x)
            assert np.linalg.norm(x) == pytest.approx(1.0)
            np.testing.assert_allclose(rq, x @ h @ x, rtol=1e-12, atol=1e-14)
            assert rq + c <= 1e-12  # x^T (h + c I) x <= 0: h + c I is not PD
            assert rq >= np.linalg.eigvalsh(h)[0] - 1e-12  # a Rayleigh quotient


@settings(max_examples=60, deadline=None)
@given(m=st.integers(1, 25), seed=st.integers(0, 2**31))
def test_tridiagonal_min_is_the_smallest_eigenvalue(m, seed):
    rng = np.random.default_rng(seed)
    alpha = rng.normal(size=m) * 10.0 ** rng.uniform(-3, 3)
    beta = rng.normal(size=m)
    t = np.diag(alpha) + np.diag(beta[: m - 1], 1) + np.diag(beta[: m - 1], -1)
    ref = np.linalg.eigvalsh(t)[0]
    scale = np.abs(t).max()
    assert abs(tridiagonal_min(alpha, beta, m) - ref) <= 1e-13 * scale


@pytest.mark.parametrize("n", (1, 6, 20, 60))
def test_lanczos_min_bounds_the_smallest_eigenvalue(n, rng):
    h = random_sym(rng, n)
    x = rng.normal(size=n)
    mu = np.linalg.eigvalsh(h)
    norm = float(np.abs(h).sum(axis=1).max())
    theta_full = lanczos_min(h, x, n, norm)
    np.testing.assert_allclose(theta_full, mu[0], rtol=1e-9, atol=1e-12)  # whole space
    theta = lanczos_min(h, x, 5, norm)
    assert theta >= mu[0] - 1e-12  # a Ritz value never undershoots
    assert theta <= x @ h @ x / (x @ x) + 1e-12  # and improves on the start's quotient


def test_lanczos_stops_on_an_invariant_subspace():
    h = np.diag([-3.0, 1.0, 2.0, 5.0])
    x = np.array([1.0, 1.0, 0.0, 0.0])  # spans an invariant plane: two steps say it all
    assert lanczos_min(h, x, 4, 5.0) == pytest.approx(-3.0, rel=1e-14)


def test_gershgorin_shift_makes_h_semidefinite(rng):
    for n in (1, 3, 30):
        h = random_sym(rng, n)
        shift, norm = gershgorin_shift(h)
        mu = np.linalg.eigvalsh(h)
        assert -mu[0] <= shift + 1e-12 * norm
        assert norm >= np.abs(mu).max()


def test_cholesky_solve_solves(rng):
    for n in (1, 7, 50):
        a = random_sym(rng, n, shift=n + 1.0)
        f = a.copy()
        assert cholesky_inplace(f) == 0
        b = rng.normal(size=n)
        out = np.empty(n)
        cholesky_solve(f, b, out)
        np.testing.assert_allclose(out, np.linalg.solve(a, b), rtol=1e-10)


@pytest.mark.parametrize("n", (1, 2, 10, 45))
def test_definite_shift_brackets_minus_mu_min(n, rng):
    for _ in range(5):
        h = random_sym(rng, n)
        lam0 = 1e-6
        t_true = -np.linalg.eigvalsh(h)[0]
        work, x = np.empty((n, n)), np.empty(n)
        searched, t, lo, hi, nfact = definite_shift(h, lam0, work, x)
        if t_true < lam0:
            assert not searched
            continue
        assert searched and t == hi
        assert lo <= t_true * (1 + 1e-12) and t_true <= hi
        assert hi <= RATIO * lo * (1 + 1e-12)
        assert np.linalg.eigvalsh(h + hi * np.eye(n))[0] > -1e-12 * np.abs(h).max()
        assert 1 <= nfact <= 6


def test_safeguarded_step_on_definite_and_indefinite_h(rng):
    for n in (1, 5, 33):
        for shift in (0.0, 3.0):  # PD, then mostly indefinite
            h = random_sym(rng, n, shift=shift * np.sqrt(n)) if shift else random_sym(rng, n)
            if shift:
                h = h @ h.T + np.eye(n)
            g = rng.normal(size=n)
            dq = np.empty(n)
            lam, lo, hi, nfact, ok = safeguarded_step(h, g, 1e-4, 2.0, dq)
            assert ok
            t_true = -np.linalg.eigvalsh(h)[0]
            if t_true < 1e-4:
                assert lam == 1e-4 and nfact == 1
            else:
                assert 2.0 * t_true <= lam - 1e-4 <= 2.0 * RATIO * t_true * (1 + 1e-12)
            np.testing.assert_allclose((h + lam * np.eye(n)) @ dq, -g, rtol=1e-9, atol=1e-9)
            assert g @ dq < 0


def test_safeguarded_step_refuses_non_finite_input(rng):
    h = random_sym(rng, 4)
    g = rng.normal(size=4)
    dq = np.empty(4)
    for bad_h, bad_g in ((h, g.copy()), (h.copy(), g)):
        if bad_h is h:
            bad_g[2] = np.inf
        else:
            bad_h[1, 3] = bad_h[3, 1] = np.nan
        assert safeguarded_step(bad_h, bad_g, 1e-6, 2.0, dq)[-1] is False
    assert safeguarded_step(h, g, 1e-6, 2.0, dq)[-1] is True
