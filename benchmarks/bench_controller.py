"""Latency of one controller tick among moving spheres, on one core.

A tick is :meth:`newtonapf.control.Controller.step`: the evaluation at the measured
configuration, the local model, the direction, the scaling to the velocity limits and
the continuous check of the tick's joint path. The loop around it (moving the spheres
by their velocities, integrating the command) is not timed.

Scenes are seeded: M spheres of radius 4-6 cm placed with their surfaces 6-15 cm from
random points of the arm at its start, moving in random directions at 0.02-0.1 m/s,
their paths at least 0.3 m from the base's vertical axis (nearer the base the links can
barely move, and no controller can outrun an obstacle there), with self-collision and
joint limits (the scene defaults). The issue's target for
iiwa14 or Panda with 10 moving spheres is p50 <= 100 us and p99 <= 300 us.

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
from newtonapf.scene import load_scene, scene_from_dict  # noqa: E402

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


def time_ticks(scene_dict: dict, velocities: np.ndarray, ticks: int) -> dict[str, float]:
    """Latency percentiles of ``ticks`` controller ticks at 1 kHz among moving spheres."""
    scene = scene_from_dict(scene_dict)
    problem = scene.problem
    world = problem.world
    start = world.obstacle_positions()
    motion = WorldMotion(world, {i: ConstantVelocity(start[i], velocities[i])
                                 for i in range(len(velocities))})
    c = Controller(problem, rate=1000.0)
    q = scene.q0.copy()
    for _ in range(20):  # warm-up, caches
        c.step(q)
    lat = np.empty(ticks)
    pairs = []
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        for k in range(ticks):
            motion.apply(k * c.dt)
            t0 = time.perf_counter()
            qdot = c.step(q)
            lat[k] = time.perf_counter() - t0
            q = q + qdot * c.dt
            ev = c.last.evaluation
            pairs.append(len(ev.prox.obstacle) + len(ev.prox.self_contacts))
    finally:
        gc.enable()
        gc.unfreeze()
    us = lat * 1e6
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)),
            "max": float(us.max()), "pairs": float(np.mean(pairs)),
            "recoveries": float(c.recoveries)}


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=2000)
    args = p.parse_args(argv)
    print(f"Machine: {machine()}; kernels: {backend_name()}")
    print(f"{args.ticks} ticks at 1 kHz per row; latency of Controller.step [us].\n")
    print("| robot | joints | moving spheres | mean active pairs | p50 [us] | p99 [us] "
          "| max [us] | recoveries |")
    print("|---|---|---|---|---|---|---|---|")
    rows = [
        ("iiwa14", {"robot": {"type": "urdf", "model": "iiwa14", "q0": "home"},
                    "goal": {"position": [0.2, 0.6, 0.3]}}),
        ("panda", {"robot": {"type": "urdf", "model": "panda",
                             "q0": [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]},
                   "goal": {"position": [0.5, -0.2, 0.3]}}),
    ]
    for name, base in rows:
        scene_dict, v = random_spheres(base, 10, seed=7, seconds=args.ticks / 1000.0)
        r = time_ticks(scene_dict, v, args.ticks)
        nq = scene_from_dict(scene_dict).problem.nq
        print(f"| {name} | {nq} | 10 | {r['pairs']:.1f} | {r['p50']:.1f} | {r['p99']:.1f} "
              f"| {r['max']:.0f} | {r['recoveries']:.0f} |")
    test2 = load_scene(ROOT / "scenes" / "paper_test2.toml")
    c = Controller(test2.problem, rate=1000.0)
    q = test2.q0.copy()
    lat = []
    for _ in range(args.ticks):
        t0 = time.perf_counter()
        qd = c.step(q)
        lat.append(time.perf_counter() - t0)
        q = q + qd * c.dt
    us = np.array(lat) * 1e6
    print(f"| planar 15 (paper Test 2, static) | 15 | 0 | - | {np.percentile(us, 50):.1f} "
          f"| {np.percentile(us, 99):.1f} | {us.max():.0f} | {c.recoveries} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
