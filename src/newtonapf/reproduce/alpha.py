"""The paper's step-length rule: for each method, the largest alpha that never crosses.

``python -m newtonapf.reproduce.alpha [--out FILE] [--workers N] [--scheduler ADDRESS]``
runs every method of both tests at every alpha of
:data:`~newtonapf.reproduce.config.ALPHA_GRID`, prints one row per run, and the alpha the
rule picks. The runs go through :func:`newtonapf.bench.executor.execute`, the machinery of
``newtonapf bench``: serially with ``--workers 1``, else on a loopback Dask cluster (or
the scheduler named). Every other setting is the row's scene file's
(``scenes/paper/``); the chosen alphas are written there by hand. A run "crosses" when
the continuous collision check had to shorten any of its steps: without that check the
step would have entered rho0.
"""

from __future__ import annotations

import argparse
import sys

from newtonapf.bench.executor import Cluster, Job, execute
from newtonapf.reproduce import config
from newtonapf.reproduce.runs import run_paper


def _row(job: tuple[str, str, float]) -> dict:
    test, method, alpha = job
    r = run_paper(test, method, alpha).result
    return {
        "id": f"{test}/{method}/{alpha:g}",
        "test": test,
        "method": method,
        "alpha": alpha,
        "reason": r.reason,
        "iterations": r.iterations,
        "safety_cuts": r.safety_cuts,
        "min_clearance": float(r.clearance_links.min()),
    }


def search(
    workers: int | None = 1,
    scheduler: str | None = None,
    alphas: tuple[float, ...] = config.ALPHA_GRID,
) -> list[dict]:
    """Run the whole grid; rows in grid order.

    Args:
        workers: 1 for serially in this process; N > 1 (None: the core count) for a
            loopback Dask cluster of N workers.
        scheduler: A running Dask scheduler's address, instead.
        alphas: The step lengths to try [rad]; the paper's grid by default.

    Raises:
        RuntimeError: When a run raised (its message); the search needs every row.
    """
    jobs = [
        Job(f"{t}/{m}/{a:g}", (t, m, a))
        for t in config.TESTS for m in config.METHODS[t] for a in alphas
    ]
    if scheduler is None and workers == 1:
        rows = execute(jobs, _row)
    else:
        with Cluster(workers, scheduler) as cluster:
            rows = execute(jobs, _row, cluster=cluster)
    failed = [r for r in rows if r.get("status") == "error"]
    if failed:
        raise RuntimeError(f"{failed[0]['id']}: {failed[0]['error']}")
    return rows


def _ok(row: dict, need_goal: bool) -> bool:
    return row["safety_cuts"] == 0 and (row["reason"] == "goal" or not need_goal)


def choose(rows: list[dict]) -> dict:
    """The rule as one applies it by hand: raise alpha until a run first fails.

    Test 2, per method: failing is crossing (a safety cut) or not reaching the goal,
    since Table 4 reports iterations to the goal. Test 1, shared by both methods:
    failing is either method crossing; its runs are compared "after a period of
    time" and need not reach the goal. Cuts are not monotone in alpha (a large step
    can be lucky), so the rule stops at the first failure rather than taking the
    largest safe alpha anywhere on the grid.
    """
    by = {(r["test"], r["method"], r["alpha"]): r for r in rows}
    grid = sorted({r["alpha"] for r in rows})

    def last_good(test: str, methods: tuple[str, ...], need_goal: bool) -> float | None:
        best = None
        for a in grid:
            if not all(_ok(by[(test, m, a)], need_goal) for m in methods):
                break
            best = a
        return best

    return {
        "test1": last_good("test1", config.METHODS["test1"], need_goal=False),
        "test2": {m: last_good("test2", (m,), need_goal=True) for m in config.METHODS["test2"]},
    }


def markdown(rows: list[dict], chosen: dict) -> str:
    """The search as a markdown table, with the chosen alphas."""
    lines = [
        "| test | method | alpha [rad] | safety cuts | reason | iterations | min clearance [m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['test']} | {r['method']} | {r['alpha']:g} | {r['safety_cuts']} | "
            f"{r['reason']} | {r['iterations']} | {r['min_clearance']:.4f} |"
        )
    lines.append("")
    test2 = ", ".join(f"{m} {a}" for m, a in chosen["test2"].items())
    lines.append(f"Chosen alpha [rad]: test1 (shared) {chosen['test1']}; test2: {test2}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the search and print (or write) the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", help="write the markdown table here too")
    p.add_argument("--workers", type=int, default=None,
                   help="1: serially; N: a loopback Dask cluster of N (default: the core count)")
    p.add_argument("--scheduler", help="a running Dask scheduler, e.g. tcp://host:8786")
    args = p.parse_args(argv)
    rows = search(args.workers, args.scheduler)
    text = markdown(rows, choose(rows))
    sys.stdout.write(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
