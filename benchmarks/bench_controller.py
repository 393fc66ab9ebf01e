"""Latency of one controller tick among moving spheres, on one core, compiled and Python.

A tick is :meth:`newtonapf.control.Controller.step`: the evaluation at the measured
configuration, the local model and the direction (the law), the safety filter's QP with
the moving spheres' rows, the jerk-limited generator and the check of the tick's track
(the tick and the braking to rest), with the cut-back. By default it is one compiled call
(:mod:`newtonapf.control.fused`); the Python tick, its reference, is timed beside it in
the same run. The loop around it (moving the spheres, taking the command's position) is
not timed.

Scenes are seeded: M spheres of radius 4-6 cm placed with their surfaces 6-15 cm from
random points of the arm at its start, moving in random directions at 0.02-0.1 m/s (or
0.5-1.6 m/s for the fast rows), their paths at least 0.3 m from the base's vertical axis,
with self-collision and joint limits (the scene defaults), and the box cell of
``bench_spatial.py`` (a table and 4 fixtures, static). The issues' targets for iiwa14 or
Panda with 10 moving spheres, and for the box cell: p50 <= 100 us, p99 <= 300 us, max <=
1 ms.

Usage: ``python benchmarks/bench_controller.py [--ticks 2000]``. Prints a markdown table
with the machine and versions. The garbage collector is frozen and disabled around the
timed loop, as a real-time loop would do.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import gc  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planar import machine  # noqa: E402

from newtonapf.control import Controller  # noqa: E402
from newtonapf.control.motion import ConstantVelocity, WorldMotion  # noqa: E402
from newtonapf.kernels import backend_name  # noqa: E402
from newtonapf.scene import load_scene, read_toml, scene_from_dict  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def random_spheres(
    base: dict, m: int, seed: int, seconds: float = 2.0
) -> tuple[dict, np.ndarray]:
    """``base`` with m spheres near the arm at its start, and their velocities (m, 3).

    Each sphere starts at least ``0.3 + 0.1 * seconds`` m from the base's vertical axis
    and moves at most 0.1 m/s, so its path stays 0.3 m from it for ``seconds``.
    """
    rng = np.random.default_rng(seed)
    scene = scene_from_dict(base)
    state = scene.problem.robot.state(scene.q0)
    a, b, r = state.seg_a, state.seg_b, scene.problem.robot.radii
    spheres: list[dict] = []
    while len(spheres) < m:
        k = int(rng.integers(len(r)))
        p = a[k] + rng.uniform() * (b[k] - a[k])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        radius = float(rng.uniform(0.04, 0.06))
        c = p + u * (r[k] + radius + rng.uniform(0.06, 0.15))
        # Links near the base can barely move: keep every path 0.3 m from its axis, the
        # issue's condition for an obstacle the arm can outrun.
        if np.linalg.norm(c[:2]) < 0.3 + 0.1 * seconds:
            continue
        trial = {**base, "obstacles": [*spheres, {"type": "sphere", "center": c.tolist(),
                                                  "radius": radius}]}
        try:
            scene_from_dict(trial)
        except Exception:  # noqa: BLE001 - a sphere the start collides with: draw again
            continue
        spheres.append(trial["obstacles"][-1])
    v = rng.normal(size=(m, 3))
    v *= (rng.uniform(0.02, 0.1, m) / np.linalg.norm(v, axis=1))[:, None]
    return {**base, "obstacles": spheres}, v


def time_ticks(scene_dict: dict, velocities: np.ndarray, ticks: int, fused: bool = True,
               rate: float = 1000.0) -> dict[str, float]:
    """Latency percentiles of ``ticks`` controller ticks among moving spheres [us].

    Returns:
        ``p50``, ``p99``, ``max`` [us], ``pairs`` (mean hard rows of the filter: the pairs
        within their influence distance), the controller's counters, and ``checks`` (the
        most distance queries one tick's checks made).
    """
    scene = scene_from_dict(scene_dict)
    problem = scene.problem
    world = problem.world
    start = world.obstacle_positions()
    motion = WorldMotion(world, {i: ConstantVelocity(start[i], velocities[i])
                                 for i in range(len(velocities))})
    c = Controller(problem, rate=rate, fused=fused)
    q = scene.q0.copy()
    for _ in range(20):  # warm-up, caches
        c.step(q)
    c.reset(scene.q0)
    q = scene.q0.copy()
    lat = np.empty(ticks)
    pairs = np.empty(ticks)
    checks = 0
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        for k in range(ticks):
            motion.apply(k * c.dt)
            t0 = time.perf_counter()
            c.step(q)
            lat[k] = time.perf_counter() - t0
            q = c.command.q.copy()
            report = c.last if c.fused is None else None
            pairs[k] = (c.fused.info[4] if c.fused is not None
                        else len(report.evaluation.prox.obstacle)
                        + len(report.evaluation.prox.self_contacts))
            checks = max(checks, int(c.fused.info[2]) if c.fused is not None else report.checks)
    finally:
        gc.enable()
        gc.unfreeze()
    us = lat * 1e6
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)),
            "max": float(us.max()), "pairs": float(np.mean(pairs)),
            "recoveries": float(c.recoveries), "safe_stops": float(c.safe_stops),
            "evasions": float(c.evasions), "infeasible": float(c.infeasible_ticks),
            "checks": float(checks)}


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--python-ticks", type=int, default=200,
                   help="ticks of the Python tick, timed beside the compiled one")
    args = p.parse_args(argv)
    from bench_spatial import cell_scene

    print(f"Machine: {machine()}; kernels: {backend_name()}")
    print(f"{args.ticks} compiled ticks at 1 kHz per row ({args.python_ticks} of the Python "
          "tick); latency of Controller.step [us].\n")
    print("| scene | joints | obstacles | mean rows within influence | p50 [us] | p99 [us] "
          "| max [us] | most checks in a tick | Python tick p50 [us] | compiled/Python "
          "| recoveries, safe stops, evasions, infeasible |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    arms = [
        ("iiwa14", {"robot": {"type": "urdf", "model": "iiwa14", "q0": "home"},
                    "goal": {"position": [0.2, 0.6, 0.3]}}),
        ("panda", {"robot": {"type": "urdf", "model": "panda",
                             "q0": [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]},
                   "goal": {"position": [0.5, -0.2, 0.3]}}),
    ]
    rows = []
    for name, base in arms:
        scene_dict, v = random_spheres(base, 10, seed=7, seconds=args.ticks / 1000.0)
        rows.append((f"{name}, 10 spheres at 0.02-0.1 m/s", scene_dict, v))
        fast = v / np.linalg.norm(v, axis=1)[:, None] * np.linspace(0.5, 1.6, len(v))[:, None]
        rows.append((f"{name}, 10 spheres at 0.5-1.6 m/s", scene_dict, fast))
    cell = cell_scene()
    rows.append(("iiwa14 box cell (table + 4 boxes)", cell, np.zeros((len(cell["obstacles"]),
                                                                       3))))
    path = ROOT / "scenes" / "paper_test2.toml"
    test2 = load_scene(path)
    rows.append(("planar 15 (paper Test 2, static)", read_toml(path),
                 np.zeros((test2.problem.world.n_obstacles, 2))))
    for label, scene_dict, v in rows:
        r = time_ticks(scene_dict, v, args.ticks)
        py = time_ticks(scene_dict, v, args.python_ticks, fused=False)
        problem = scene_from_dict(scene_dict).problem
        print(f"| {label} | {problem.nq} | {problem.world.n_obstacles} | {r['pairs']:.1f} "
              f"| {r['p50']:.1f} | {r['p99']:.1f} | {r['max']:.0f} | {r['checks']:.0f} "
              f"| {py['p50']:.0f} | {r['p50'] / py['p50']:.3f} | {r['recoveries']:.0f}, "
              f"{r['safe_stops']:.0f}, {r['evasions']:.0f}, {r['infeasible']:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
