"""The safety filter's QP solver (kernels/qp.py) against proxsuite.

The problem: minimise ``1/2 sum w (x - x0)^2 + sum mu max(0, b - a x)`` within a box.
proxsuite solves the same problem written with one slack per row; its solution is the
reference. The random problems are those ``benchmarks/bench_qp.py`` times
(``bench_qp.problem``): feasible ones are built around a point that meets every row
strictly, so they are feasible by construction; infeasible ones carry rows that ask for
more than the box allows.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from newtonapf.kernels import qp

proxsuite = pytest.importorskip("proxsuite")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_qp  # noqa: E402  (the random problems: benchmarks/bench_qp.py's generator)


def _proxsuite(x0, w, lo, hi, a, b, mu):
    """The reference: the problem with slacks in proxsuite, solved tightly."""
    x, _, solved = bench_qp.proxsuite_solve(x0, w, lo, hi, a, b, mu, eps_abs=1e-11,
                                            max_iter=100_000)
    assert solved
    return x


def _objective(x, x0, w, a, b, mu):
    return 0.5 * float(np.sum(w * (x - x0) ** 2)) + float(mu @ np.maximum(0.0, b - a @ x))


_problem = bench_qp.problem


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
