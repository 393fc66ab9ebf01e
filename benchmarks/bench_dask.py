"""The sweep machinery's cost: Dask's per-task overhead, and serial vs. local-cluster throughput.

Two measurements, in one run on one machine:

1. **Per-task overhead.** ``--tasks`` jobs that do nothing go through
   :func:`newtonapf.bench.executor.execute` on a loopback ``LocalCluster`` of 2 worker
   processes, one job per task, then in the default batches. Wall time / jobs is what
   the scheduler, the transport and the client loop cost per task (the jobs themselves
   cost nothing). The issue's target: under 5 ms, or batch until it is.
2. **Throughput.** ``suites/planar_random.toml`` with ``--limit K`` scenes (all three
   variants), run by :func:`newtonapf.bench.sweep.run_suite` serially in this process
   (``--workers 1``) and then on a fresh 2-worker local cluster, each into its own empty
   folder. The wall time includes everything ``newtonapf bench`` does: drawing and
   checking the scenes, starting the cluster, the runs, writing runs.parquet (not the
   report). Their rows are compared on every column except the timings
   (:data:`newtonapf.bench.task.TIMING_KEYS`). The issue's target: 1.7x the serial
   throughput with 2 workers, on ``--limit 1000``.

Usage: ``python benchmarks/bench_dask.py [--limit 1000] [--tasks 2000] [--out DIR]``. Prints a
markdown table with the machine, the load average before and after, and versions.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planar import machine  # noqa: E402

from newtonapf.bench.executor import Cluster, Job, batch_size, execute  # noqa: E402
from newtonapf.bench.suite import load_suite  # noqa: E402
from newtonapf.bench.sweep import run_suite, write_outputs  # noqa: E402
from newtonapf.bench.task import TIMING_KEYS  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def nothing(i: int) -> dict:
    """A job that does nothing."""
    return {"id": str(i)}


def overhead(n: int) -> list[tuple[str, int, float]]:
    """(batching, tasks, seconds per job) for ``n`` empty jobs on 2 local workers."""
    jobs = [Job(str(i), i) for i in range(n)]
    out = []
    with Cluster(workers=2, dashboard="127.0.0.1:0") as cluster:
        execute(jobs[:50], nothing, cluster=cluster, batch=1)  # warm the workers
        for label, size in (("1 job per task", 1), ("default batches", batch_size(n, 2))):
            t0 = time.perf_counter()
            execute(jobs, nothing, cluster=cluster, batch=size)
            out.append((label, -(-n // size), (time.perf_counter() - t0) / n))
    return out


def throughput(limit: int, out: Path | None) -> tuple[dict, dict, int, int, dict, dict]:
    """Serial and 2-worker sweeps of planar_random.

    Returns:
        Per mode: wall time [s], runs; the rows that differ, the rows compared; per
        mode: this process's CPU time [s] (the client's, and the scheduler's for a local
        cluster), and the sum of the runs' own wall times [s].

    With ``out``, the 2-worker sweep's folder is kept there, and its report (summary.md
    and plots) is written after the timing.
    """
    suite = load_suite(ROOT / "suites" / "planar_random.toml")
    wall, rows, cpu, busy = {}, {}, {}, {}
    for mode, kw in (("serial (--workers 1)", {"workers": 1}), ("2 workers", {"workers": 2})):
        with tempfile.TemporaryDirectory() as tmp:
            d = out if out is not None and kw["workers"] == 2 else Path(tmp)
            if (d / "runs.jsonl").exists():
                raise SystemExit(f"{d} holds an earlier sweep; give an empty --out")
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_suite(suite, d, limit=limit, report=False, **kw)
            wall[mode] = time.perf_counter() - t0
            cpu[mode] = time.process_time() - c0
            busy[mode] = sum(r["wall_seconds"] or 0.0 for r in res.rows)
            rows[mode] = res.rows
            if d == out:
                write_outputs(suite, res.rows, d, report=True)
    a, b = rows.values()
    mismatches = sum(
        1 for x, y in zip(a, b, strict=True)
        if {k: v for k, v in x.items() if k not in TIMING_KEYS}
        != {k: v for k, v in y.items() if k not in TIMING_KEYS}
    )
    return wall, {m: len(r) for m, r in rows.items()}, mismatches, len(a), cpu, busy


def main() -> None:
    """Measure and print the tables."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--limit", type=int, default=1000, help="planar_random scenes (default 1000)")
    p.add_argument("--tasks", type=int, default=2000, help="empty jobs for the overhead")
    p.add_argument("--out", type=Path, help="keep the 2-worker sweep (and its report) here")
    args = p.parse_args()
    load0 = os.getloadavg()
    print(f"# {machine()}")
    print(f"# load average before: {load0[0]:.2f}\n")
    print("| per-task overhead, 2 local workers | tasks | ms per job |")
    print("|---|---|---|")
    for label, tasks, seconds in overhead(args.tasks):
        print(f"| {label} | {tasks} | {seconds * 1e3:.3f} |")
    if args.limit == 0:
        return
    wall, runs, mismatches, n, cpu, busy = throughput(args.limit, args.out)
    serial = wall["serial (--workers 1)"]
    print(f"\n| planar_random --limit {args.limit} | runs | wall [s] | runs/s | vs serial "
          "| client CPU [s] | sum of run times [s] |")
    print("|---|---|---|---|---|---|---|")
    for mode, seconds in wall.items():
        print(f"| {mode} | {runs[mode]} | {seconds:.1f} | {runs[mode] / seconds:.2f} | "
              f"{serial / seconds:.2f}x | {cpu[mode]:.1f} | {busy[mode]:.1f} |")
    print(f"\nrows differing outside the timing columns: {mismatches} of {n}")
    print(f"# load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
