"""Latency of the Panda's controller tick beside a point cloud of 0 to 30 000 points.

The tick is :meth:`newtonapf.control.Controller.step`, compiled (:mod:`newtonapf.control.
fused`) with the safety filter on, as ``bench_controller.py`` times it. The cloud is one
``points`` obstacle (radius 5 mm): a wall of points 1.0 m x 0.9 m, jittered by 1 cm, in
the plane y = 0.25 m beside the arm (about 10 cm from its nearest link at the start),
or the same number of points at random in a 0.4 x 0.2 x 0.5 m box behind that plane.
The arm tracks a goal in front of it, so the links near the cloud stay within their
influence distance. The second table is the broad phase itself: one link/cloud
distance through the grid (:func:`newtonapf.kernels.obstacles.obstacle_rho`) against
brute force over every point, at the start configuration's links, in the same run.

The issue's target: tick p50 <= 300 us with 10 000 points.

Usage: ``python benchmarks/bench_points.py [--ticks 2000]``. Prints markdown tables with
the machine and versions.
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
from bench_controller import time_ticks  # noqa: E402
from bench_planar import machine, numba_version  # noqa: E402

from newtonapf.kernels import backend_name  # noqa: E402
from newtonapf.kernels.cloud import brute_nearest  # noqa: E402
from newtonapf.kernels.obstacles import lower_bound, obstacle_rho  # noqa: E402
from newtonapf.scene import scene_from_dict  # noqa: E402

PANDA = {"robot": {"type": "urdf", "model": "panda",
                   "q0": [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]},
         "goal": {"position": [0.5, -0.2, 0.3]}}
RADIUS = 0.005
"""The point radius [m]."""


def wall(n: int, seed: int) -> np.ndarray:
    """(n, 3) points of a jittered wall in the plane y = 0.25 m [m]."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(size=(n, 2))
    x = 0.0 + 1.0 * u[:, 0]
    z = 0.0 + 0.9 * u[:, 1]
    y = 0.25 + rng.uniform(0.0, 0.01, n)
    return np.column_stack((x, y, z))


def box(n: int, seed: int) -> np.ndarray:
    """(n, 3) points at random in the box x 0.2..0.6, y 0.25..0.45, z 0.0..0.5 [m]."""
    rng = np.random.default_rng(seed)
    return rng.uniform([0.2, 0.25, 0.0], [0.6, 0.45, 0.5], size=(n, 3))


def cloud_scene(points: np.ndarray) -> dict:
    """The Panda scene with the cloud as its one obstacle (none when empty)."""
    obstacles = [{"type": "points", "points": points.tolist(), "radius": RADIUS}]
    return {**PANDA, "obstacles": obstacles}


def query_times(points: np.ndarray, repeat: int) -> tuple[float, float, int]:
    """(grid, brute) median time of one link/cloud distance [us], and the links within reach."""
    scene = scene_from_dict(cloud_scene(points))
    problem = scene.problem
    kernel = problem._kernel
    state = problem.robot.state(scene.q0)
    a, b, r = state.seg_a, state.seg_b, problem.robot.radii
    obst, hull, reach = kernel.obst, kernel.hull, problem._reach
    near = 0
    for i in range(len(r)):  # compile, and check the two agree
        args = (*map(float, a[i]), *map(float, b[i]))
        grid = obstacle_rho(obst, hull, 0, *args, float(r[i]), reach)
        s2, _, _ = brute_nearest(obst, hull, 0, *args)
        exact = np.sqrt(s2) - r[i] - RADIUS
        assert (abs(grid - exact) < 1e-12) if exact < reach else (reach <= grid <= exact)
        near += int(exact < reach)
    out = []
    for brute in (False, True):
        runs = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            for i in range(len(r)):
                args = (*map(float, a[i]), *map(float, b[i]))
                if brute:
                    lower_bound(obst, 0, *args, float(r[i]))
                    brute_nearest(obst, hull, 0, *args)
                else:
                    obstacle_rho(obst, hull, 0, *args, float(r[i]), reach)
            runs.append((time.perf_counter() - t0) / len(r))
        out.append(float(np.median(runs)) * 1e6)
    return out[0], out[1], near


def main(argv: list[str] | None = None) -> int:
    """Print the tables."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--sizes", type=int, nargs="*", default=[0, 1000, 10000, 30000])
    p.add_argument("--repeat", type=int, default=200)
    args = p.parse_args(argv)
    print(f"Machine: {machine()}, numba {numba_version()}; kernels: {backend_name()}")
    print(f"{args.ticks} compiled ticks at 1 kHz per row, filter on; latency of "
          "Controller.step [us]; point radius 5 mm.\n")
    print("| cloud | points | mean rows within influence | p50 [us] | p99 [us] | max [us] "
          "| most checks in a tick | recoveries, safe stops, evasions, infeasible |")
    print("|---|---|---|---|---|---|---|---|")
    queries = []
    for shape, make in (("wall", wall), ("box", box)):
        for n in args.sizes:
            if shape == "box" and n == 0:
                continue
            pts = make(n, seed=3)
            r = time_ticks(cloud_scene(pts), np.zeros((1, 3)), args.ticks)
            print(f"| {shape} | {n} | {r['pairs']:.1f} | {r['p50']:.1f} | {r['p99']:.1f} "
                  f"| {r['max']:.0f} | {r['checks']:.0f} | {r['recoveries']:.0f}, "
                  f"{r['safe_stops']:.0f}, {r['evasions']:.0f}, {r['infeasible']:.0f} |")
            if n:
                queries.append((shape, n, *query_times(pts, args.repeat)))
    print("\nOne link/cloud distance at the start configuration (median over "
          f"{args.repeat} sweeps of every link) [us]:\n")
    print("| cloud | points | links within reach | grid [us] | brute force [us] "
          "| grid/brute |")
    print("|---|---|---|---|---|---|")
    for shape, n, grid, brute, near in queries:
        print(f"| {shape} | {n} | {near} | {grid:.2f} | {brute:.1f} | {grid / brute:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
