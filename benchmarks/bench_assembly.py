"""Assembly of eq. 3's Hessian: direct ``B^T (D B)`` against the suffix-sum kernels.

A planar chain of nq links of 3 m / nq in a curled pose carries P control points at
random places on its links, each with a random symmetric (indefinite) 2 x 2 Hessian,
as the repulsion fields produce them. Three ways to the same (nq, nq) matrix:

- ``direct``: :attr:`newtonapf.assembly.Model.hessian` from prebuilt rows B (2P x nq)
  and D B, the engine's reference path (the Jacobians themselves are not timed);
- ``points``: :func:`newtonapf.kernels.suffix.planar_points_hessian` on the P points;
- ``pairs``: :func:`newtonapf.kernels.suffix.planar_pairs_hessian` on P self-collision
  pairs (``J = J_a - J_b``), against the direct product of those rows.

Medians of ``--repeat`` calls, one thread. Usage:
``python benchmarks/bench_assembly.py [--repeat 200]``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

from newtonapf.assembly import Model  # noqa: E402
from newtonapf.kernels.suffix import planar_pairs_hessian, planar_points_hessian  # noqa: E402
from newtonapf.kinematics import PlanarChain  # noqa: E402

SIZES = (15, 50, 100, 200)
POINTS = (20, 100, 400)


def median_us(fn, repeat: int) -> float:
    """Median wall time of ``fn()`` [us]."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times)


def case(nq: int, p: int, seed: int = 0):
    """Seeded inputs: origins, points and pairs with their rows for the direct product."""
    rng = np.random.default_rng(seed)
    chain = PlanarChain(3.0 / nq, nq)
    q = rng.normal(scale=4.0 / nq, size=nq)
    state = chain.state(q)
    origins = state.seg_a.copy()

    def on_links(links):
        t = rng.uniform(0, 1, links.size)[:, None]
        return state.seg_a[links] + t * (state.seg_b[links] - state.seg_a[links])

    a = rng.normal(size=(p, 2, 2))
    hess = a + np.swapaxes(a, 1, 2)
    links = rng.integers(0, nq, p)
    pts = on_links(links)
    jac = state.point_jacobians(links, pts)
    la = rng.integers(0, nq, p)
    lb = np.minimum(la + rng.integers(2, 20, p), nq - 1)
    pa, pb = on_links(la), on_links(lb)
    jpair = state.point_jacobians(la, pa) - state.point_jacobians(lb, pb)

    def model(j):
        return Model(0.0, np.zeros(nq), j.reshape(-1, nq), np.matmul(hess, j).reshape(-1, nq))

    return origins, links, pts, la, pa, lb, pb, hess, model(jac), model(jpair)


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__}, one thread; medians of {args.repeat} [us]\n")
    print("| nq | P | direct points | suffix points | ratio | direct pairs | suffix pairs "
          "| ratio |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for nq in SIZES:
        for p in POINTS:
            origins, links, pts, la, pa, lb, pb, hess, mp, mq = case(nq, p)
            out = np.zeros((nq, nq))

            def points(args=(origins, links, pts, hess, out)):
                args[-1][:] = 0.0
                planar_points_hessian(*args)

            def pairs(args=(origins, la, pa, lb, pb, hess, out)):
                args[-1][:] = 0.0
                planar_pairs_hessian(*args)

            dp = median_us(lambda m=mp: m.hessian, args.repeat)
            sp = median_us(points, args.repeat)
            dq = median_us(lambda m=mq: m.hessian, args.repeat)
            sq = median_us(pairs, args.repeat)
            print(f"| {nq} | {p} | {dp:.1f} | {sp:.1f} | {dp / sp:.1f}x | {dq:.1f} | {sq:.1f} "
                  f"| {dq / sq:.1f}x |")


if __name__ == "__main__":
    main()
