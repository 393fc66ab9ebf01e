"""Executable trajectories of shipped plans: duration against the path tolerance, and cost.

For each scene the plan is solved with its own settings, then timed with
``newtonapf.trajectory.time_parameterize`` (toppra, the scene's limits, sampled at
``control.rate``, 1 kHz by default) at three path tolerances. Columns:

- ``stop [s]``: the fastest motion that follows the verified path exactly, stopping at
  every iterate (the sum over segments of the rest-to-rest time along a straight line
  under the box limits: a trapezoid, or a triangle when the segment is short);
- ``T(tol) [s]``: the duration of the timed trajectory rounded within ``tol`` rad;
- ``dev [rad]``: the largest distance of a sample to the verified path at 1e-3 rad;
- ``toppra [ms]`` / ``check [ms]``: wall time at 1e-3 rad of the time law (grid,
  TOPPRA, sampling) and of the continuous check of every segment between samples;
  medians of ``--repeat`` runs.

Usage: ``python benchmarks/bench_trajectory.py [--repeat 3]``. Prints a markdown table
with the machine and versions.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from importlib.metadata import version  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planar import machine  # noqa: E402

from newtonapf.scene import load_scene  # noqa: E402
from newtonapf.solver import solve  # noqa: E402
from newtonapf.trajectory import resolve_limits, time_parameterize  # noqa: E402
from newtonapf.trajectory.path import blended_path  # noqa: E402
from newtonapf.trajectory.timing import timed  # noqa: E402
from newtonapf.trajectory.verify import first_unsafe_segment  # noqa: E402

SCENES = ("paper_test1", "paper_test2", "chain20_spheres", "iiwa_spheres", "iiwa_pose",
          "panda_shelf", "panda_crossing")
TOLERANCES = (1e-4, 1e-3, 1e-2)


def stop_at_every_iterate(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> float:
    """Rest-to-rest time along each straight segment under box limits, summed [s]."""
    total = 0.0
    for dq in np.diff(q, axis=0):
        length = float(np.linalg.norm(dq))
        if length == 0.0:
            continue
        u = np.abs(dq) / length
        m = u > 0
        vmax = float(np.min(v[m] / u[m]))
        amax = float(np.min(a[m] / u[m]))
        if length >= vmax * vmax / amax:
            total += length / vmax + vmax / amax
        else:
            total += 2.0 * np.sqrt(length / amax)
    return total


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    print(f"{machine()}; toppra {version('toppra')}\n")
    head = ["scene", "nq", "iterates", "rate [Hz]", "stop [s]",
            *(f"T({t:g}) [s]" for t in TOLERANCES), "dev [rad]", "toppra [ms]", "check [ms]"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name in SCENES:
        scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / f"{name}.toml")
        result = solve(scene.problem, scene.q0, scene.settings)
        c = scene.control
        limits = resolve_limits(scene.problem.robot, c.max_joint_velocity,
                                c.max_joint_acceleration)
        dt = 1.0 / c.rate
        durations, deviation = [], 0.0
        for tol in TOLERANCES:
            traj = time_parameterize(scene.problem, result.q, limits, dt, tol)
            note = "" if traj.tolerance == tol else f" (at {traj.tolerance:g})"
            durations.append(f"{traj.duration:.3f}{note}")
            if tol == 1e-3:
                deviation = traj.deviation
        law, check = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            samples = timed(blended_path(result.q, 1e-3), limits, dt)
            t1 = time.perf_counter()
            first_unsafe_segment(scene.problem, samples.q)
            t2 = time.perf_counter()
            law.append(t1 - t0)
            check.append(t2 - t1)
        stop = stop_at_every_iterate(result.q, limits.velocity, limits.acceleration)
        row = [name, str(scene.problem.nq), str(result.q.shape[0]), f"{c.rate:g}",
               f"{stop:.3f}", *durations, f"{deviation:.2g}",
               f"{1e3 * np.median(law):.0f}", f"{1e3 * np.median(check):.0f}"]
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
