"""The physics check: the shipped dynamic scenes with the arm in MuJoCo.

Each scene runs as ``newtonapf simulate SCENE --physics mujoco`` does (its own rate,
duration and hold, unless overridden): the controller reads MuJoCo's measured state
every tick, the joint servos track its command, and MuJoCo's own collision detection
counts the ticks with a contact between a robot geom and an obstacle geom. The issue's
target: 0 contacts and the goal reached, with the tracking error reported.

``planar_dynamic`` is listed but not run: a planar chain has no URDF, hence no inertias
and no collision solids (its links are segments, its obstacles points), so MuJoCo has
nothing honest to simulate.

Usage: ``python benchmarks/bench_physics.py [--rate HZ] [--duration S] [--kinematic]``
(``--kinematic`` also runs each scene without physics, for comparison). Prints a
markdown table with the machine and versions. The controller tick p50 is the
summary's ``latency_us.p50``; the MuJoCo tick p50 is the median time of one tick's
substeps (:meth:`MujocoPlant.apply`).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planar import machine  # noqa: E402

from newtonapf.control.physics import MujocoPlant  # noqa: E402
from newtonapf.control.simulate import simulate, simulation_summary  # noqa: E402
from newtonapf.scene import load_scene  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENES = ("panda_crossing", "iiwa_sweep", "planar_dynamic")


class TimedPlant(MujocoPlant):
    """The MuJoCo plant, timing each tick's :meth:`apply` (its substeps) [s]."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.times: list[float] = []

    def apply(self, q, qd, qdd, t) -> None:
        """See :meth:`MujocoPlant.apply`."""
        t0 = time.perf_counter()
        super().apply(q, qd, qdd, t)
        self.times.append(time.perf_counter() - t0)


def run(name: str, rate: float | None, duration: float | None, physics: bool) -> dict:
    """One scene's summary, with the plant's gains and the wall time [s]."""
    scene = load_scene(ROOT / "scenes" / f"{name}.toml")
    c = scene.control
    hz = rate or c.rate
    plant = TimedPlant(scene.problem, hz) if physics else None
    t0 = time.perf_counter()
    result = simulate(
        scene.problem, scene.q0, scene.controller(hz), motion=scene.motion,
        duration=duration or c.duration, hold=c.hold, tolerance=scene.settings.tolerance,
        orientation_tolerance=scene.settings.orientation_tolerance, plant=plant,
    )
    out = simulation_summary(result)
    out["wall"] = time.perf_counter() - t0
    out["plant"] = plant
    return out


def fmt(v: float | None, spec: str) -> str:
    """A number, or n/a."""
    return "n/a" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate", type=float, help="override every scene's control.rate [Hz]")
    p.add_argument("--duration", type=float, help="override every scene's duration [s]")
    p.add_argument("--kinematic", action="store_true", help="also run without physics")
    p.add_argument("--scenes", nargs="*", default=list(SCENES), choices=SCENES)
    args = p.parse_args(argv)
    print(f"# newtonapf simulate --physics mujoco\n\n{machine()}; MuJoCo {mujoco.__version__}\n")
    print("| scene | plant | rate [Hz] | ticks | reached | reason | time to goal [s] | "
          "final error [m] | min clearance [m] | violations | contacts | "
          "tracking error [rad] | servo [Hz] | substeps | controller tick p50 [us] | "
          "MuJoCo tick p50 [us] | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.scenes:
        if name == "planar_dynamic":
            print(f"| {name} | mujoco | - | - | - | not run: a planar chain has no URDF "
                  "(no inertias, segment links, point obstacles) | | | | | | | | | | | |")
            continue
        for physics in ((True, False) if args.kinematic else (True,)):
            s = run(name, args.rate, args.duration, physics)
            g = s["plant"].gains if physics else None
            step = float(np.median(s["plant"].times)) * 1e6 if physics else None
            print(
                f"| {name} | {'mujoco' if physics else 'none'} | {s['rate']:g} | {s['ticks']} "
                f"| {'yes' if s['converged'] else 'no'} | {s['reason']} "
                f"| {fmt(s['time_to_goal'], '.3f')} | {fmt(s['final_error'], '.2e')} "
                f"| {fmt(s['min_clearance'], '.4f')} | {s['violations']} "
                f"| {s.get('contacts', '-')} | {fmt(s.get('tracking_error'), '.2e')} "
                f"| {fmt(g.bandwidth if g else None, 'g')} | {g.substeps if g else '-'} "
                f"| {fmt(s['latency_us']['p50'], '.0f')} | {fmt(step, '.0f')} "
                f"| {s['wall']:.0f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
