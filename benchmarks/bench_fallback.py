"""The global fallback: its cost on stalled scenes, and what a background plan costs a loop.

Two tables.

1. On the first ``--scenes`` published ``planar_random`` scenes that Newton alone does not
   solve, three ways to the goal, each with the default budget (``solver.global_time``):
   ``fallback`` (Newton, then OMPL when it stalls: ``solver.fallback = "ompl"``),
   ``ompl`` (OMPL alone from the start: the benchmark peer), and the motion checks each
   made. Medians over the solved scenes; the ratio is ``ompl / fallback``.
2. A 1 kHz loop that evaluates the problem once per tick (a stand-in for a controller's
   tick) while a :class:`~newtonapf.planning.background.BackgroundPlanner` plans on its
   thread, against the same loop alone: tick latency p50, p99 and max. The planner
   shares the GIL, so the loop waits for it at most the switch interval at a time.

Usage: ``python benchmarks/bench_fallback.py [--scenes 20]``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from importlib.metadata import version  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import newtonapf.planning.validity as validity  # noqa: E402
from newtonapf.bench.draw import draw_scene  # noqa: E402
from newtonapf.bench.suite import load_suite  # noqa: E402
from newtonapf.bench.table import read_parquet  # noqa: E402
from newtonapf.planning.background import BackgroundPlanner  # noqa: E402
from newtonapf.planning.fallback import plan_globally  # noqa: E402
from newtonapf.planning.snapshot import WorldSnapshot  # noqa: E402
from newtonapf.scene import scene_from_dict  # noqa: E402
from newtonapf.solver.run import solve  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

CHECKS = [0]
_motion = validity.ConfigurationChecker.motion_is_valid


def _counted(self, a, b):
    CHECKS[0] += 1
    return _motion(self, a, b)


validity.ConfigurationChecker.motion_is_valid = _counted


def stalled_scenes(n: int) -> list[dict]:
    """The first ``n`` published planar_random scenes whose ``newton`` row failed."""
    suite = load_suite(ROOT / "suites" / "planar_random.toml")
    rows = read_parquet(ROOT / "docs" / "bench" / "planar_random" / "runs.parquet")
    failed = sorted(r["scene"] for r in rows if r["label"] == "newton" and not r["success"])
    return [draw_scene(suite.family, suite.params, suite.seed, i).scene for i in failed[:n]]


def timed(fn, *args, **kw):
    """``fn(*args, **kw)``, its wall time [s] and the motion checks it made."""
    CHECKS[0] = 0
    t0 = time.perf_counter()
    result = fn(*args, **kw)
    return result, time.perf_counter() - t0, CHECKS[0]


def costs(n: int) -> None:
    rows = {"fallback": [], "ompl": []}
    for table in stalled_scenes(n):
        scene = scene_from_dict(table)
        s = dataclasses.replace(scene.settings, fallback="ompl")
        r, sec, checks = timed(solve, scene.problem, scene.q0, s)
        rows["fallback"].append((r.converged, sec, checks, r.global_path_length))
        r, sec, checks = timed(plan_globally, scene.problem, scene.q0, s, smooth=False,
                               finish=False)
        rows["ompl"].append((r.converged, sec, checks, r.global_path_length))
    print(f"\n{n} stalled planar_random scenes, budget {s.global_time:g} s")
    print(f"{'variant':<10} {'solved':>7} {'time p50 [s]':>13} {'checks p50':>11} "
          f"{'path p50 [rad]':>15}")
    med = {}
    for name, rs in rows.items():
        won = [x for x in rs if x[0]]
        med[name] = statistics.median(x[1] for x in won) if won else float("nan")
        print(f"{name:<10} {len(won):>4}/{len(rs):<2} {med[name]:>13.3g} "
              f"{statistics.median(x[2] for x in rs):>11.0f} "
              f"{statistics.median(x[3] for x in won) if won else float('nan'):>15.3g}")
    print(f"time ratio ompl / fallback: {med['ompl'] / med['fallback']:.2f}")


def latency(seconds: float) -> None:
    table = stalled_scenes(1)[0]
    scene = scene_from_dict(table)
    problem, q = scene.problem, scene.q0
    settings = dataclasses.replace(scene.settings, fallback="ompl")

    def loop(duration: float) -> np.ndarray:
        out, end = [], time.perf_counter() + duration
        next_tick = time.perf_counter()
        while next_tick < end:
            t0 = time.perf_counter()
            problem.evaluate(q)
            out.append(time.perf_counter() - t0)
            next_tick += 1e-3
            time.sleep(max(0.0, next_tick - time.perf_counter()))
        return 1e6 * np.array(out)

    alone = loop(seconds)
    with BackgroundPlanner(lambda: scene_from_dict(table).problem, settings) as planner:
        future = planner.submit(q, WorldSnapshot.take(problem))
        beside = loop(seconds)
        busy = not future.done()
    print(f"\n1 kHz loop of Problem.evaluate, {seconds:g} s each "
          f"(switch interval {sys.getswitchinterval() * 1e3:g} ms; planner still busy at "
          f"the end: {busy})")
    print(f"{'loop':<18} {'p50 [us]':>9} {'p99 [us]':>9} {'max [us]':>10}")
    for name, t in (("alone", alone), ("beside a plan", beside)):
        print(f"{name:<18} {np.median(t):>9.1f} {np.percentile(t, 99):>9.1f} {t.max():>10.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--latency-seconds", type=float, default=3.0)
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.1f}; Python {platform.python_version()}, "
          f"numpy {np.__version__}, ompl {version('ompl')}")
    costs(args.scenes)
    latency(args.latency_seconds)


if __name__ == "__main__":
    main()
