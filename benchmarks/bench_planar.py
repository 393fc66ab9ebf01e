"""Time of one solver iteration on planar chains: Newton against gradient descent.

One iteration is what the run loop does per step minus bookkeeping: forward
kinematics and all distances at the new configuration (``Problem.evaluate``), the
assembly (``Problem.model``; gradient methods skip H) and the direction (the damped
Newton solve, or -g). The continuous collision check of the step is timed separately:
it costs nothing extra while the step is short against the clearances, and one more
distance query per advancement otherwise. The step timed moves no link more than
``STEP_MOTION``.

Scenes are seeded: a chain of N links of 0.2 m in a gently curled pose, with M point
obstacles placed 0.05-0.15 m from random points of the arm so that several pairs are
inside rho1, plus self-collision (on by default) and the default gains.

The first table is the issue's target table (issue 6) for planar chains, with both
backends timed in the same run: the compiled path (numba, the default) and the NumPy
reference path (``NEWTONAPF_KERNELS=numpy``); ratio = reference / compiled. Runs report
``seconds_per_iteration`` of ``solve`` with the safeguarded step (the default), which
excludes compilation (done when the Problem is built):

- planar 15 x 10 and 100 x 50 (the seeded scenes below): one Newton iteration,
  evaluate + model + direction, and the check of a step that moves no link more than
  2 cm;
- ``plan scenes/paper_test2.toml``: the scene as the command line loads it;
- 200 links of 0.015 m among the Test 2 obstacles, self-collision on: the Test 2 scene
  with ``links = 200`` and ``link_length = 0.015`` (the paper's 3 m arm, cut finer),
  the first ``--iterations`` iterations;
- a 40-link chain among 10 circles: the Test 2 scene with 40 links of 0.075 m, likewise.

The second table compares Newton with gradient descent on the default backend.

Usage: ``python benchmarks/bench_planar.py [--repeat 2000] [--iterations 100]
[--skip-test2]``. Prints markdown tables of medians with the machine and versions, and
the Test 2 time-to-goal ratio.
"""

from __future__ import annotations

import os

# One core, as the targets are stated: a multi-threaded BLAS only adds contention on
# matrices this small. Must be set before numpy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

import newtonapf.kernels  # noqa: E402
from newtonapf.defaults import default_k_rep  # noqa: E402
from newtonapf.fields import (  # noqa: E402
    Barrier,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres  # noqa: E402
from newtonapf.geometry.proximity import World  # noqa: E402
from newtonapf.kinematics import PlanarChain  # noqa: E402
from newtonapf.problem import Problem  # noqa: E402
from newtonapf.solver.newton import newton_step  # noqa: E402
from newtonapf.solver.run import default_damping  # noqa: E402
from newtonapf.solver.safety import step_is_safe  # noqa: E402

RHO0, RHO1 = 0.03, 0.13


def scene(n: int, m: int, seed: int = 0) -> tuple[Problem, np.ndarray]:
    """A seeded chain of n links among m point obstacles near the arm."""
    rng = np.random.default_rng(seed)
    robot = PlanarChain(0.2, n)
    q = np.full(n, 2.0 * np.pi / n * 0.5)
    q[0] = np.pi / 2
    st = robot.state(q)
    centers = np.zeros((0, 2))
    while centers.shape[0] < m:
        links = rng.integers(0, n, m)
        t = rng.uniform(0.0, 1.0, m)
        base = st.seg_a[links] + t[:, None] * (st.seg_b[links] - st.seg_a[links])
        angle = rng.uniform(0, 2 * np.pi, m)
        dist = rng.uniform(0.05, 0.15, m)
        cand = base + dist[:, None] * np.stack((np.cos(angle), np.sin(angle)), 1)
        # Keep the start clear of every forbidden zone.
        rho = Spheres(cand, 0.0).distances(st.seg_a, st.seg_b, robot.radii).min(axis=0)
        centers = np.concatenate((centers, cand[rho > RHO0 + 0.01]))[:m]
    world = World(robot, [Spheres(centers, 0.0)])
    k = default_k_rep(1.0, RHO0, RHO1)
    fields = [
        ObstacleRepulsion(Barrier(RHO0, RHO1, k, "paper_c1")),
        SelfCollisionRepulsion(Barrier(0.01, 0.05, default_k_rep(1.0, 0.01, 0.05), "paper_c1")),
    ]
    goal = st.p_world_ee + np.array([0.3, -0.2])
    return Problem(robot, world, PositionAttraction(goal), fields, RHO0, 0.01), q


def median_us(fn, repeat: int) -> float:
    """Median wall time of one call [us]."""
    for _ in range(max(10, repeat // 20)):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1e3


STEP_MOTION = 0.02
"""Largest link motion of the step whose collision check is timed [m]: a typical step."""


def time_iteration(problem: Problem, q: np.ndarray, repeat: int) -> dict:
    """Median times [us] of one Newton and one gradient iteration and of a step check.

    Also returns the active pairs (obstacle, self), joints near a limit and H rows.
    """
    damping = default_damping("safeguarded")
    ev = problem.evaluate(q)
    model = problem.model(ev)

    def newton():
        e = problem.evaluate(q)
        newton_step(problem.model(e), damping)

    def gradient():
        e = problem.evaluate(q)
        return -problem.model(e, hessian=False).g

    dq = newton_step(model, damping).dq
    dq *= STEP_MOTION / max(float(problem.robot.motion_bound(dq, ev.state).max()), 1e-12)
    return {
        "nq": problem.nq,
        "links": problem.robot.n_links,
        "m": problem.world.n_obstacles,
        "obstacle": len(ev.prox.obstacle),
        "self": len(ev.prox.self_contacts),
        "joints": int(np.count_nonzero(ev.clearance.joints < 0.15)),
        "rows": model.rows.shape[0],
        "newton": median_us(newton, repeat),
        "gradient": median_us(gradient, repeat),
        "check": median_us(lambda: step_is_safe(problem, ev, dq), repeat),
    }


def test2_time_to_goal(repeat: int = 3) -> dict:
    """Wall time of ``solve`` to the goal on Test 2, paper step, reproduction settings.

    The rows are the reproduction's own scenes (``newtonapf/scenes/paper/``); the scene
    is loaded and the solver warmed up first; the median of ``repeat`` solves is reported
    (one for gradient descent, whose runs take seconds).
    """
    from newtonapf.reproduce.runs import load_row
    from newtonapf.solver.run import SolverSettings, solve

    out = {}
    for method, runs in (("newton", repeat), ("gd", 1)):
        scene = load_row("test2", method)
        solve(scene.problem, scene.q0, SolverSettings(method=method, max_iterations=5))
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            r = solve(scene.problem, scene.q0, scene.settings)
            times.append(time.perf_counter() - t0)
        out[method] = (statistics.median(times), r.iterations, r.reason)
    return out


def with_backend(problem: Problem, backend: str) -> Problem:
    """The same problem built again on ``backend`` (``numba`` or ``numpy``)."""
    old = os.environ.get("NEWTONAPF_KERNELS")
    os.environ["NEWTONAPF_KERNELS"] = backend
    try:
        return Problem(
            problem.robot, problem.world, problem.attraction,
            problem.fields[len(problem.goal_fields):], problem.rho0, problem.self_rho0,
            problem.full_hessian, tuple(problem.goal_fields[1:]),
        )
    finally:
        if old is None:
            del os.environ["NEWTONAPF_KERNELS"]
        else:
            os.environ["NEWTONAPF_KERNELS"] = old


def seconds_per_iteration(problem: Problem, q0: np.ndarray, settings, runs: int = 3):
    """Median ``seconds_per_iteration`` of ``runs`` solves [s], and the last result."""
    from newtonapf.solver.run import solve

    times, r = [], None
    for _ in range(runs):
        r = solve(problem, q0, settings)
        times.append(r.seconds_per_iteration)
    return statistics.median(times), r


def test2_scene(links: int | None = None, link_length: float | None = None):
    """``scenes/paper_test2.toml`` as ``plan`` loads it, optionally with another arm."""
    from importlib.resources import files

    from newtonapf.scene.build import scene_from_dict
    from newtonapf.scene.load import read_toml

    table = read_toml(files("newtonapf") / "scenes" / "paper_test2.toml")
    if links is not None:
        table["robot"]["links"] = links
        table["robot"]["link_length"] = link_length
    return scene_from_dict(table, source="paper_test2.toml")


TARGETS = {
    "planar 15 x 10: one Newton iteration [us]": 30.0,
    "planar 15 x 10: step check of a 2 cm step [us]": 10.0,
    "plan scenes/paper_test2.toml: seconds_per_iteration [us]": 100.0,
    "planar 100 x 50: one Newton iteration [us]": 300.0,
    "planar 200 x 0.015 m, Test 2 obstacles: seconds_per_iteration [us]": 3000.0,
    "planar 40 x 0.075 m, Test 2 obstacles: seconds_per_iteration [us]": 500.0,
}


def target_rows(repeat: int, iterations: int):
    """(case, compiled [us], reference [us], note) for each row of the target table."""
    from newtonapf.solver.run import SolverSettings

    keys = list(TARGETS)
    for n, m, k_it, k_check in ((15, 10, 0, 1), (100, 50, 3, None)):
        problem, q = scene(n, m)
        rep = repeat if n < 100 else max(repeat // 10, 20)
        fast = time_iteration(with_backend(problem, "numba"), q, rep)
        ref = time_iteration(with_backend(problem, "numpy"), q, rep)
        note = f"{fast['obstacle']} + {fast['self']} active pairs, {fast['rows']} H rows"
        yield keys[k_it], fast["newton"], ref["newton"], note
        if k_check is not None:
            yield keys[k_check], fast["check"], ref["check"], "one distance query at the end"
    sc = test2_scene()
    row = []
    for backend in ("numba", "numpy"):
        t, r = seconds_per_iteration(with_backend(sc.problem, backend), sc.q0, sc.settings)
        row.append(1e6 * t)
    yield keys[2], row[0], row[1], f"{r.iterations} it, {r.reason}"
    sc = test2_scene(200, 0.015)
    settings = SolverSettings(max_iterations=iterations, tolerance=sc.settings.tolerance)
    row = []
    for backend in ("numba", "numpy"):
        t, r = seconds_per_iteration(with_backend(sc.problem, backend), sc.q0, settings, 1)
        row.append(1e6 * t)
    yield keys[4], row[0], row[1], f"first {r.iterations} it, {r.reason}"
    sc = test2_scene(40, 0.075)
    settings = SolverSettings(max_iterations=iterations, tolerance=sc.settings.tolerance)
    row = []
    for backend in ("numba", "numpy"):
        t, r = seconds_per_iteration(with_backend(sc.problem, backend), sc.q0, settings, 1)
        row.append(1e6 * t)
    yield keys[5], row[0], row[1], f"{r.iterations} it, {r.reason}"


def cpu_name(default: str | None = None) -> str:
    """The CPU's model name from /proc/cpuinfo, else ``default`` (the platform's)."""
    cpu = default or platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    return cpu


def machine() -> str:
    """One line naming the machine and the versions."""
    cpu = cpu_name()
    return (
        f"{cpu}, {os.cpu_count()} cores, {os.environ.get('OPENBLAS_NUM_THREADS')} BLAS "
        f"thread; Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}"
    )


def numba_version() -> str:
    """The installed numba's version."""
    import numba

    return numba.__version__


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2000)
    p.add_argument("--iterations", type=int, default=100,
                   help="iterations of the 200- and 40-link runs")
    p.add_argument("--skip-test2", action="store_true")
    args = p.parse_args(argv)
    print(f"Machine: {machine()}, numba {numba_version()}")
    print("Issue 6 targets, both backends in this run (medians; ratio = NumPy reference / "
          "compiled):\n")
    print("| case | compiled | NumPy reference | ratio | target | |")
    print("|---|---|---|---|---|---|")
    for case, fast, ref, note in target_rows(args.repeat, args.iterations):
        print(f"| {case} | {fast:.1f} | {ref:.1f} | {ref / fast:.1f}x | "
              f"<= {TARGETS[case]:g} | {note} |")
        sys.stdout.flush()
    print(f"\nDefault backend ({newtonapf.kernels.backend_name()}). "
          "Medians of one iteration [us]; ratio = Newton / gradient, same run.\n")
    print("| links | obstacles | active pairs | H rows | Newton [us] | gradient [us] | ratio "
          "| step check [us] |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (15, 50, 100, 200):
        for m in (10, 50):
            problem, q = scene(n, m)
            r = time_iteration(problem, q, args.repeat if n < 100 else args.repeat // 4)
            active = r["obstacle"] + r["self"]
            print(f"| {n} | {r['m']} | {active} | {r['rows']} | {r['newton']:.1f} | "
                  f"{r['gradient']:.1f} | {r['newton'] / r['gradient']:.2f} | {r['check']:.1f} |")
            sys.stdout.flush()
    if not args.skip_test2:
        t = test2_time_to_goal()
        (tn, itn, rn), (tg, itg, rg) = t["newton"], t["gd"]
        print(f"\nTest 2 time to goal (paper step): Newton {tn:.3f} s ({itn} it, {rn}), "
              f"gradient descent {tg:.3f} s ({itg} it, {rg}); GD/Newton = {tg / tn:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
