"""The safety filter's QP solver against proxsuite: same solutions, cost per solve.

Random filter-shaped problems: n joints, a velocity box, m barrier rows of which a
quarter conflict (so some problems are infeasible and the L1-penalty solution is the
least-violating one). newtonapf's compiled dual active-set solver
(``newtonapf.kernels.qp.solve``), cold and warm-started from the previous solve's
multipliers, against proxsuite's dense ProxQP on the same problem written with slack
variables (``eps_abs = 1e-9``). The table gives the largest difference of the solutions
and the median cost of one solve, called from Python.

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


def problem(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, ...]:
    """One random filter-shaped problem: (x0, w, lo, hi, a, b, mu)."""
    x0 = rng.uniform(-1.2, 1.2, n)
    w = np.ones(n)
    lo, hi = -np.ones(n), np.ones(n)
    a = rng.normal(size=(m, n))
    a /= np.linalg.norm(a, axis=1)[:, None]
    b = rng.uniform(-0.5, 0.3, m)
    b[: m // 4] += 1.0  # some rows ask for more than the box allows
    return x0, w, lo, hi, a, b, np.full(m, 1e4)


def proxsuite_solve(x0, w, lo, hi, a, b, mu):
    """The same problem in proxsuite, with one slack per row; (x, seconds)."""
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
    solver.settings.eps_abs = 1e-9
    solver.settings.eps_rel = 0.0
    solver.settings.verbose = False
    t0 = time.perf_counter()
    solver.init(h, g, None, None, c, lower, upper)
    solver.solve()
    return solver.results.x[:n], time.perf_counter() - t0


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
        for _ in range(args.problems):
            x0, w, lo, hi, a, b, mu = problem(rng, n, m)
            x, lam = np.empty(n), np.zeros(m)
            t0 = time.perf_counter()
            qp.solve(x0, w, lo, hi, a, b, mu, lam, x)
            t1 = time.perf_counter()
            qp.solve(x0, w, lo, hi, a, b, mu, lam, x)  # warm: the multipliers just found
            t2 = time.perf_counter()
            xr, tp = proxsuite_solve(x0, w, lo, hi, a, b, mu)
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
