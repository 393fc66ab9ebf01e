"""The safety filter's QP solver against proxsuite: same solutions, cost per solve.

Random filter-shaped problems (:func:`problem`, the tests' generator too): n joints, a
box, m barrier rows; every other problem is infeasible by construction (a third of its
rows ask for more than the box allows: the L1-penalty solution is the least-violating
one). newtonapf's compiled dual active-set solver
(``newtonapf.kernels.qp.solve``), cold and warm-started from the previous solve's
multipliers, against proxsuite's dense ProxQP on the same problem written with slack
variables (``eps_abs = 1e-9``). The table gives how many solutions violate a row (the infeasible
problems, and feasible ones with a soft row it pays to break), the largest difference of
the solutions and the median cost of one solve, called from Python.

Usage: ``python benchmarks/bench_qp.py [--problems 300]`` (needs ``proxsuite``, in the
``test`` extra).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planar import machine  # noqa: E402

from newtonapf.kernels import qp  # noqa: E402


def problem(rng: np.random.Generator, feasible: bool, n: int | None = None,
            m: int | None = None) -> tuple[np.ndarray, ...]:
    """One random filter-shaped problem: (x0, w, lo, hi, a, b, mu).

    Normalised rows, a box, a target x0 partly outside it, weights in [0.2, 5]. A
    feasible problem is built around a point that meets every row with a margin inside
    the box; an infeasible one has a third of its rows ask for more than the box allows.
    The penalties are the filter's hard ones (1e4), or in some problems mixed with soft
    ones (10). ``tests/test_control_qp.py`` checks the solver on the same problems.

    Args:
        rng: The generator.
        feasible: Feasible by construction, or infeasible by construction.
        n: Joints; drawn in 2-9 when None.
        m: Rows; drawn in 1-24 when None.
    """
    n = int(rng.integers(2, 10)) if n is None else n
    m = int(rng.integers(1, 25)) if m is None else m
    x0 = rng.uniform(-1.5, 1.5, n)
    w = rng.uniform(0.2, 5.0, n)
    lo, hi = -rng.uniform(0.3, 2.0, n), rng.uniform(0.3, 2.0, n)
    a = rng.normal(size=(m, n))
    a /= np.linalg.norm(a, axis=1)[:, None]
    if feasible:
        inside = rng.uniform(0.8 * lo, 0.8 * hi)
        b = a @ inside - rng.uniform(0.01, 0.5, m)
    else:
        b = rng.uniform(-0.5, 0.3, m)
        k = max(1, m // 3)
        b[:k] = np.abs(a[:k]) @ np.maximum(-lo, hi) + rng.uniform(0.1, 1.0, k)
    mu = np.full(m, 1e4) if rng.random() < 0.6 else rng.choice([10.0, 1e4], m)
    return x0, w, lo, hi, a, b, mu


def proxsuite_solve(x0, w, lo, hi, a, b, mu, eps_abs: float = 1e-9,
                    max_iter: int | None = None) -> tuple[np.ndarray, float, bool]:
    """The same problem in proxsuite's dense ProxQP, with one slack per row.

    Returns:
        ``(x, seconds, solved)``: the solution's first n entries, the time of init and
        solve [s], and whether proxsuite says it solved the problem.
    """
    import proxsuite

    n, m = x0.size, b.size
    big = n + m
    h = np.zeros((big, big))
    h[:n, :n] = np.diag(w)
    g = np.concatenate((-w * x0, mu))
    c = np.vstack((np.hstack((a, np.eye(m))), np.eye(big)))
    lower = np.concatenate((b, lo, np.zeros(m)))
    upper = np.concatenate((np.full(m, 1e20), hi, np.full(m, 1e20)))
    solver = proxsuite.proxqp.dense.QP(big, 0, c.shape[0])
    solver.settings.eps_abs = eps_abs
    solver.settings.eps_rel = 0.0
    if max_iter is not None:
        solver.settings.max_iter = max_iter
    solver.settings.verbose = False
    t0 = time.perf_counter()
    solver.init(h, g, None, None, c, lower, upper)
    solver.solve()
    seconds = time.perf_counter() - t0
    solved = solver.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return solver.results.x[:n], seconds, solved


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=300)
    args = ap.parse_args(argv)
    qp.warm_up()
    import proxsuite

    print(f"Machine: {machine()}; proxsuite {proxsuite.__version__}")
    print()
    print("| joints | rows | problems | infeasible | largest solution difference | "
          "newtonapf cold p50 [us] | newtonapf warm p50 [us] | proxsuite p50 [us] |")
    print("|---|---|---|---|---|---|---|---|")
    for n, m in ((7, 10), (7, 30), (15, 20)):
        rng = np.random.default_rng(n * 100 + m)
        cold, warm, prox, worst, infeasible = [], [], [], 0.0, 0
        for i in range(args.problems):
            x0, w, lo, hi, a, b, mu = problem(rng, i % 2 == 0, n, m)
            x, lam = np.empty(n), np.zeros(m)
            t0 = time.perf_counter()
            qp.solve(x0, w, lo, hi, a, b, mu, lam, x)
            t1 = time.perf_counter()
            qp.solve(x0, w, lo, hi, a, b, mu, lam, x)  # warm: the multipliers just found
            t2 = time.perf_counter()
            xr, tp, _ = proxsuite_solve(x0, w, lo, hi, a, b, mu)
            cold.append(t1 - t0)
            warm.append(t2 - t1)
            prox.append(tp)
            worst = max(worst, float(np.max(np.abs(x - xr))))
            infeasible += bool(np.max(b - a @ x) > 1e-6)
        print(f"| {n} | {m} | {args.problems} | {infeasible} | {worst:.1e} | "
              f"{np.median(cold) * 1e6:.1f} | {np.median(warm) * 1e6:.1f} | "
              f"{np.median(prox) * 1e6:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
