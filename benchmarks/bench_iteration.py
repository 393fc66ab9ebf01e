"""Issue 17's planner table: one planning iteration, compiled against the NumPy reference.

Every row of issue 17's planner targets in one run, both backends timed side by side:
the compiled path (numba, the default) and the NumPy reference path
(``NEWTONAPF_KERNELS=numpy``, the problem rebuilt on it). The scenes and the timing
are those of ``bench_planar.py`` and ``bench_spatial.py`` (imported, not copied):

- planar 15 x 10, planar 100 x 50, iiwa14 with 10 spheres: one Newton iteration
  (evaluate + model + direction) at a seeded configuration, median of ``--repeat``;
- ``plan paper_test2``, ``plan iiwa_spheres``, ``plan iiwa_pose``: ``seconds_per_iteration``
  of ``solve`` with the scene's own settings, median of ``--runs`` solves;
- 200 links of 0.015 m and 40 links of 0.075 m among the Test 2 obstacles:
  ``seconds_per_iteration`` of the first ``--iterations`` iterations.

Two rows without a target show items 3 and 4: ``plan paper_test2`` with the paper's fixed
step (its damped-least-squares damping needs the spectrum of H) and with gradient
descent under the safeguarded step; for the latter, the median number of continuous
checks per iteration (``PlanResult.checks``; target <= 3) is printed too.

Columns: compiled and reference [us]; for the ``solve`` rows, also the compiled kernels
driven one piece at a time from Python (``compiled_step.ENABLED = False``: the iteration
before it was fused) [us]; ``ref / compiled``; ``vs T2 ref`` = compiled over
the reference's ``plan paper_test2`` iteration measured in this run (the normalisation
issue 17 uses); the target and whether the compiled figure meets it.

Usage: ``python benchmarks/bench_iteration.py [--repeat 2000] [--runs 3]
[--iterations 100]``.
"""

from __future__ import annotations

# isort: off
import one_core  # first: one BLAS thread before numpy; benchmarks/ importable
# isort: on

import argparse
import sys
from importlib.resources import files

import numpy as np
from bench_planar import (
    scene,
    seconds_per_iteration,
    test2_scene,
    time_iteration,
    with_backend,
)
from bench_spatial import cases

from newtonapf.scene.load import load_scene
from newtonapf.solver import compiled_step
from newtonapf.solver.run import SolverSettings

TARGETS = {
    "planar 15 x 10: one Newton iteration": 30.0,
    "plan paper_test2: seconds_per_iteration": 60.0,
    "planar 100 x 50: one Newton iteration": 300.0,
    "planar 200 x 0.015 m (Test 2 obstacles): seconds_per_iteration": 3000.0,
    "planar 40 x 0.075 m (Test 2 obstacles): seconds_per_iteration": 400.0,
    "iiwa14, 10 spheres: one Newton iteration": 40.0,
    "plan iiwa_spheres: seconds_per_iteration": 100.0,
    "plan iiwa_pose (box, half-space): seconds_per_iteration": 150.0,
    "plan paper_test2, step paper: seconds_per_iteration": None,
    "plan paper_test2, method gd: seconds_per_iteration": None,
}


def _both(fn) -> tuple[float, float | None, float, object]:
    """(compiled, None, reference, last compiled result) of ``fn(backend) -> (us, result)``."""
    fast, r = fn("numba")
    ref, _ = fn("numpy")
    return fast, None, ref, r


def _three(fn) -> tuple[float, float, float, object]:
    """(fused, compiled with the Python iteration, reference, last fused result).

    The middle column runs the same compiled kernels with the iteration's pieces
    called one by one from Python (``compiled_step.ENABLED = False``).
    """
    fast, r = fn("numba")
    compiled_step.ENABLED = False
    try:
        unfused, _ = fn("numba")
    finally:
        compiled_step.ENABLED = True
    ref, _ = fn("numpy")
    return fast, unfused, ref, r


def _iteration(problem, q, repeat: int):
    def fn(backend):
        r = time_iteration(with_backend(problem, backend), q, repeat)
        return r["newton"], r
    return fn


def _solve(sc, settings, runs: int):
    def fn(backend):
        t, r = seconds_per_iteration(with_backend(sc.problem, backend), sc.q0, settings, runs)
        return 1e6 * t, r
    return fn


def rows(repeat: int, runs: int, iterations: int):
    """(case, compiled [us], Python iteration [us] or None, reference [us], note) per row."""
    keys = iter(TARGETS)
    problem, q = scene(15, 10)
    fast, mid, ref, r = _both(_iteration(problem, q, repeat))
    yield next(keys), fast, mid, ref, f"{r['rows']} H rows"
    t2 = test2_scene()
    fast, mid, ref, r = _three(_solve(t2, t2.settings, runs))
    yield next(keys), fast, mid, ref, f"{r.iterations} it, {r.reason}"
    problem, q = scene(100, 50)
    fast, mid, ref, r = _both(_iteration(problem, q, max(repeat // 10, 20)))
    yield next(keys), fast, mid, ref, f"{r['rows']} H rows"
    for links, length in ((200, 0.015), (40, 0.075)):
        sc = test2_scene(links, length)
        settings = SolverSettings(max_iterations=iterations, tolerance=sc.settings.tolerance)
        fast, mid, ref, r = _three(_solve(sc, settings, 1))
        yield next(keys), fast, mid, ref, f"first {r.iterations} it, {r.reason}"
    problem, q = cases()["iiwa14"]
    fast, mid, ref, r = _both(_iteration(problem, q, repeat))
    yield next(keys), fast, mid, ref, f"{r['rows']} H rows"
    for name in ("iiwa_spheres", "iiwa_pose"):
        sc = load_scene(files("newtonapf") / "scenes" / f"{name}.toml")
        fast, mid, ref, r = _three(_solve(sc, sc.settings, runs))
        yield next(keys), fast, mid, ref, f"{r.iterations} it, {r.reason}"
    fast, mid, ref, r = _three(_solve(t2, t2.with_overrides(step="paper").settings, runs))
    yield next(keys), fast, mid, ref, f"{r.iterations} it, {r.reason}"
    fast, mid, ref, r = _three(_solve(t2, t2.with_overrides(method="gd").settings, 1))
    checks = float(np.median(r.checks[1:]))
    yield next(keys), fast, mid, ref, (f"{r.iterations} it, {r.reason}; median checks per "
                                  f"iteration {checks:g} (target <= 3)")


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2000, help="calls per timed iteration")
    p.add_argument("--runs", type=int, default=3, help="solves per plan row")
    p.add_argument("--iterations", type=int, default=100,
                   help="iterations of the 200- and 40-link runs")
    args = p.parse_args(argv)
    print(one_core.versions_line())
    print("Issue 17 planner targets, both backends in this run (medians [us]):\n")
    print("| case | compiled | compiled, Python iteration | NumPy reference | ref / compiled "
          "| vs T2 ref | target | met | |")
    print("|---|---|---|---|---|---|---|---|---|")
    table = list(rows(args.repeat, args.runs, args.iterations))
    t2_ref = next(ref for case, _, _, ref, _ in table
                  if case == "plan paper_test2: seconds_per_iteration")
    for case, fast, mid, ref, note in table:
        target = TARGETS[case]
        met = "" if target is None else ("yes" if fast <= target else "no")
        shown = "" if target is None else f"<= {target:g}"
        unfused = "" if mid is None else f"{mid:.1f}"
        print(f"| {case} | {fast:.1f} | {unfused} | {ref:.1f} | {ref / fast:.2f}x "
              f"| {fast / t2_ref:.3f}x | {shown} | {met} | {note} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
