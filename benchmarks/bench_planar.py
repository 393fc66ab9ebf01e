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

Usage: ``python benchmarks/bench_planar.py [--repeat 2000]``. Prints a markdown table
of medians with the machine and versions, and the Test 2 time-to-goal ratio.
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

    The scene is loaded and the solver warmed up first; the median of ``repeat`` solves
    is reported (one for gradient descent, whose runs take seconds).
    """
    from newtonapf.reproduce import config
    from newtonapf.reproduce.runs import load
    from newtonapf.solver.run import SolverSettings, solve

    scene = load("test2", config.PAPER_PROFILE)
    out = {}
    for method, runs in (("newton", repeat), ("gd", 1)):
        settings = SolverSettings(
            method=method, step="paper", alpha=config.ALPHA["test2"][method],
            tolerance=scene.settings.tolerance, max_iterations=config.MAX_ITERATIONS["test2"],
            stall_window=config.STALL_WINDOW,
        )
        solve(scene.problem, scene.q0, SolverSettings(method=method, max_iterations=5))
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            r = solve(scene.problem, scene.q0, settings)
            times.append(time.perf_counter() - t0)
        out[method] = (statistics.median(times), r.iterations, r.reason)
    return out


def machine() -> str:
    """One line naming the machine and the versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}"
    )


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2000)
    p.add_argument("--skip-test2", action="store_true")
    args = p.parse_args(argv)
    print(f"Machine: {machine()}")
    print("Medians of one iteration [us]; ratio = Newton / gradient, same run.\n")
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
