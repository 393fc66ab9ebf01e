"""The safety filter's QP solver (kernels/qp.py) against proxsuite.

The problem: minimise ``1/2 sum w (x - x0)^2 + sum mu max(0, b - a x)`` within a box.
proxsuite solves the same problem written with one slack per row; its solution is the
reference. Feasible problems are built around a point that meets every row strictly, so
they are feasible by construction; infeasible ones carry rows that ask for more than the
box allows.
"""

from __future__ import annotations

import numpy as np
import pytest

from newtonapf.kernels import qp

proxsuite = pytest.importorskip("proxsuite")


def _proxsuite(x0, w, lo, hi, a, b, mu):
    """The problem with slacks s >= 0, a x + s >= b, in proxsuite's dense ProxQP."""
    n, m = x0.size, b.size
    big = n + m
    h = np.zeros((big, big))
    h[:n, :n] = np.diag(w)
    g = np.concatenate((-w * x0, mu))
    c = np.vstack((np.hstack((a, np.eye(m))), np.eye(big)))
    lower = np.concatenate((b, lo, np.zeros(m)))
    upper = np.concatenate((np.full(m, 1e20), hi, np.full(m, 1e20)))
    solver = proxsuite.proxqp.dense.QP(big, 0, c.shape[0])
    solver.settings.eps_abs = 1e-11
    solver.settings.eps_rel = 0.0
    solver.settings.max_iter = 100_000
    solver.settings.verbose = False
    solver.init(h, g, None, None, c, lower, upper)
    solver.solve()
    assert solver.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return solver.results.x[:n]


def _objective(x, x0, w, a, b, mu):
    return 0.5 * float(np.sum(w * (x - x0) ** 2)) + float(mu @ np.maximum(0.0, b - a @ x))


def _problem(rng, feasible: bool):
    """A filter-shaped problem: normalised rows, a box, x0 partly outside it."""
    n = int(rng.integers(2, 10))
    m = int(rng.integers(1, 25))
    x0 = rng.uniform(-1.5, 1.5, n)
    w = rng.uniform(0.2, 5.0, n)
    lo, hi = -rng.uniform(0.3, 2.0, n), rng.uniform(0.3, 2.0, n)
    a = rng.normal(size=(m, n))
    a /= np.linalg.norm(a, axis=1)[:, None]
    if feasible:
        # Every row holds with a margin at a point inside the box.
        inside = rng.uniform(0.8 * lo, 0.8 * hi)
        b = a @ inside - rng.uniform(0.01, 0.5, m)
    else:
        b = rng.uniform(-0.5, 0.3, m)
        k = max(1, m // 3)
        b[:k] = np.abs(a[:k]) @ np.maximum(-lo, hi) + rng.uniform(0.1, 1.0, k)
    # Hard-row penalties, as the filter's; some problems with mixed (soft) penalties.
    mu = np.full(m, 1e4) if rng.random() < 0.6 else rng.choice([10.0, 1e4], m)
    return x0, w, lo, hi, a, b, mu


def _solve(x0, w, lo, hi, a, b, mu, lam=None):
    x = np.empty(x0.size)
    lam = np.zeros(b.size) if lam is None else lam
    status, iters = qp.solve(x0, w, lo, hi, a, b, mu, lam, x)
    return x, lam, status, iters


@pytest.mark.parametrize("feasible", [True, False])
def test_the_solution_equals_proxsuite(feasible):
    rng = np.random.default_rng(1 + feasible)
    for _ in range(120):
        prob = _problem(rng, feasible)
        x0, w, lo, hi, a, b, mu = prob
        x, _, status, _ = _solve(*prob)
        assert status == qp.OK
        ref = _proxsuite(*prob)
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-7)
        # The box is hard.
        assert np.all(x >= lo) and np.all(x <= hi)
        viol = b - a @ x
        if feasible:
            # Every row is met (the penalties are exact).
            assert np.max(viol) <= 1e-9
        else:
            assert np.max(viol) > 1e-3  # it cannot be met
            # Least-violating: no point does better on the penalised objective.
            assert _objective(x, *prob[:2], a, b, mu) <= _objective(ref, *prob[:2], a, b, mu) \
                + 1e-7 * (1 + abs(_objective(ref, *prob[:2], a, b, mu)))


def test_infeasible_rows_are_violated_least_where_the_penalty_is_largest():
    # Two rows that contradict each other in one joint: x >= 0.5 and x <= -0.5. With
    # the first one weighing more, the solution meets it and violates the other.
    x0, w, lo, hi = np.zeros(1), np.ones(1), -np.ones(1), np.ones(1)
    a = np.array([[1.0], [-1.0]])
    b = np.array([0.5, 0.5])
    for mu, expect in (([1e4, 10.0], 0.5), ([10.0, 1e4], -0.5)):
        x, _, _, _ = _solve(x0, w, lo, hi, a, b, np.array(mu))
        np.testing.assert_allclose(x, [expect], atol=1e-12)
        np.testing.assert_allclose(x, _proxsuite(x0, w, lo, hi, a, b, np.array(mu)), atol=1e-7)


def test_an_unconstrained_point_inside_the_box_is_returned_as_it_is():
    rng = np.random.default_rng(5)
    x0 = rng.uniform(-0.5, 0.5, 6)
    a = np.eye(6)
    b = x0 - 1.0  # slack rows
    x, lam, _, iters = _solve(x0, np.ones(6), -np.ones(6), np.ones(6), a, b, np.full(6, 1e4))
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(lam, 0.0)
    assert iters == 0


@pytest.mark.parametrize("feasible", [True, False])
def test_a_warm_start_from_the_solution_returns_it_at_once(feasible):
    # The filter warm-starts every tick from the last multipliers: from the solution's
    # own multipliers the solver must stop at once, with the same point.
    rng = np.random.default_rng(30 + feasible)
    for _ in range(60):
        prob = _problem(rng, feasible)
        x, lam, _, cold = _solve(*prob)
        x2, lam2, status, warm = _solve(*prob, lam=lam.copy())
        assert status == qp.OK
        np.testing.assert_allclose(x2, x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(lam2, lam, rtol=0, atol=1e-9 * max(1.0, lam.max()))
        assert warm == 0, (cold, warm)
