"""The controller's global fallback on the published dynamic suite's ``duration`` failures.

The published ``docs/bench/dynamic`` sweep has ``controller newton`` runs that ended with
reason ``duration``: safe, but not at the goal when the simulated time ran out (stuck in
a local minimum among the moving spheres, or still on the way). This takes a seeded
subset of those scenes and runs each twice with today's controller, the same scene and
overrides as the published variant: without the fallback, and with it
(``solver.fallback = "ompl"``, the default ``control.stall_time``). It prints one line per
run and a table: how many still end by ``duration``, reach the goal, or violate.

Usage: ``python benchmarks/fallback_duration.py [--scenes 10] [--seed 0]``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from importlib.metadata import version  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from newtonapf.bench.draw import draw_scene  # noqa: E402
from newtonapf.bench.suite import RunId, load_suite  # noqa: E402
from newtonapf.bench.sweep import specs  # noqa: E402
from newtonapf.bench.table import read_parquet  # noqa: E402
from newtonapf.bench.task import RunSpec, run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
VARIANT = "controller newton"


def main(argv: list[str] | None = None) -> int:
    """Run the subset and print the comparison."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=10, help="scenes drawn from the failures")
    p.add_argument("--seed", type=int, default=0, help="seed of the subset's draw")
    args = p.parse_args(argv)
    suite = load_suite(ROOT / "suites" / "dynamic.toml")
    published = read_parquet(ROOT / "docs" / "bench" / "dynamic" / "runs.parquet")
    failed = sorted(r["scene"] for r in published
                    if r["label"] == VARIANT and r["reason"] == "duration")
    rng = np.random.default_rng(args.seed)
    # In the seeded permutation's order: any prefix of the run is a seeded subset too.
    chosen = [int(s) for s in rng.permutation(failed)[:args.scenes]]
    variant = next(i for i, v in enumerate(suite.variants) if v.label == VARIANT)
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"Python {platform.python_version()}, numpy {version('numpy')}, "
          f"ompl {version('ompl')}")
    print(f"# {len(failed)} published `{VARIANT}` runs ended by duration; "
          f"{len(chosen)} drawn with seed {args.seed}: {chosen}")
    counts = {"none": {}, "ompl": {}}
    for index in chosen:
        scene = draw_scene(suite.family, suite.params, suite.seed, index)
        (job,) = specs(suite, scene, [RunId(index, variant, 0)])
        base: RunSpec = job.payload
        for fallback in ("none", "ompl"):
            spec = RunSpec(base.id, base.scene, {**base.overrides, "solver.fallback": fallback},
                           base.mode, base.timeout, base.identity)
            row = run(spec)
            outcome = ("goal" if row.get("success") else
                       "violation" if (row.get("violations") or 0) > 0 else
                       str(row.get("reason")))
            counts[fallback][outcome] = counts[fallback].get(outcome, 0) + 1
            print(f"scene {index:3d} fallback={fallback:4s}: {outcome:9s} "
                  f"reason={row.get('reason')} error={row.get('final_error')} "
                  f"violations={row.get('violations')} used={row.get('fallback_used')} "
                  f"replans={row.get('replans')} plan_s={row.get('global_planning_time')} "
                  f"wall={row.get('wall_seconds'):.1f} s", flush=True)
    n = len(chosen)
    print()
    print("| fallback | scenes | goal, no violation | duration | violation | other |")
    print("|---|---:|---:|---:|---:|---:|")
    for fallback, c in counts.items():
        other = n - c.get("goal", 0) - c.get("duration", 0) - c.get("violation", 0)
        print(f"| {fallback} | {n} | {c.get('goal', 0)} | {c.get('duration', 0)} | "
              f"{c.get('violation', 0)} | {other} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
