"""The controller's trajectory generator against ruckig: same profiles, cost per tick.

Both take a 7-joint state with the Panda's limits (Franka's acceleration and jerk, the
URDF's velocity) toward a target velocity that changes every 7 ticks (a random walk),
for 20 000 ticks at 1 kHz and 100 Hz: ruckig 0.19's velocity interface without
synchronisation (``Ruckig.update``, driven from Python as a controller would), and
newtonapf's compiled generator (``newtonapf.kernels.otg.step``). The table gives the
largest difference of their states (they follow the same time-optimal profiles), and
the median cost of one update, called from Python.

Usage: ``python benchmarks/bench_otg.py [--ticks 20000]`` (needs ``ruckig``, in the
``test`` extra).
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
from bench_planar import machine  # noqa: E402

from newtonapf.control.limits import MAKER_LIMITS  # noqa: E402
from newtonapf.kernels import otg  # noqa: E402

VMAX = np.array([2.175] * 4 + [2.61] * 3)
AMAX = np.array(MAKER_LIMITS["panda"][0])
JMAX = np.array(MAKER_LIMITS["panda"][1])


def run(dt: float, ticks: int, seed: int = 0) -> dict[str, float]:
    """Both generators over one random walk of targets; worst difference and median costs."""
    from ruckig import ControlInterface, InputParameter, OutputParameter, Ruckig, Synchronization

    n = 7
    rk = Ruckig(n, dt)
    inp, out = InputParameter(n), OutputParameter(n)
    inp.control_interface = ControlInterface.Velocity
    inp.synchronization = Synchronization.No
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = VMAX, AMAX, JMAX
    inp.current_position = [0.0] * n
    inp.current_velocity = [0.0] * n
    inp.current_acceleration = [0.0] * n
    rng = np.random.default_rng(seed)
    p, v, a, vt = (np.zeros(n) for _ in range(4))
    p1, v1, a1 = np.empty(n), np.empty(n), np.empty(n)
    t_rk, t_ours, worst = [], [], 0.0
    for k in range(ticks):
        if k % 7 == 0:
            vt = np.clip(vt + rng.normal(size=n) * 0.5, -VMAX, VMAX)
        t0 = time.perf_counter()
        inp.target_velocity = vt.tolist()
        rk.update(inp, out)
        out.pass_to_input(inp)
        t1 = time.perf_counter()
        otg.step(p, v, a, vt, AMAX, JMAX, dt, p1, v1, a1)
        t2 = time.perf_counter()
        t_rk.append(t1 - t0)
        t_ours.append(t2 - t1)
        worst = max(worst, float(np.max(np.abs(np.array(out.new_position) - p1))),
                    float(np.max(np.abs(np.array(out.new_velocity) - v1))))
        p, v, a = p1.copy(), v1.copy(), a1.copy()
    return {"worst": worst, "ruckig": float(np.median(t_rk)) * 1e6,
            "ours": float(np.median(t_ours)) * 1e6}


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args(argv)
    otg.warm_up()
    from importlib.metadata import version

    print(f"Machine: {machine()}; ruckig {version('ruckig')}")
    print()
    print("| rate [Hz] | ticks | largest state difference | ruckig p50 [us] | newtonapf p50 [us] |")
    print("|---|---|---|---|---|")
    for rate in (1000.0, 100.0):
        r = run(1.0 / rate, args.ticks)
        print(f"| {rate:g} | {args.ticks} | {r['worst']:.1e} | {r['ruckig']:.2f} | "
              f"{r['ours']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
