"""The sweep on a real Dask cluster (2 worker processes on loopback) against a serial run.

Each test runs a small planar suite: the same rows, bit for bit except wall times, from
a serial run and from the cluster; resuming; a worker killed by its pid mid-sweep; a
run that raises; a run that hangs past its limit.
"""

from __future__ import annotations

import json
import os
import signal
import threading

import pytest

import bench_jobs
from newtonapf.bench.executor import Cluster, Job, execute
from newtonapf.bench.journal import RUNS
from newtonapf.bench.suite import suite_from_dict
from newtonapf.bench.sweep import run_suite
from newtonapf.bench.table import read_parquet
from newtonapf.bench.task import TIMING_KEYS

SUITE = {
    "name": "small_planar",
    "family": "planar_random",
    "seed": 7,
    "count": 6,
    "timeout": 60.0,
    "family_params": {"links": [4, 8], "obstacles": [2, 5], "reach": 2.0},
    "variants": [
        {"label": "newton", "solver.method": "newton", "solver.max_iterations": 150},
        {"label": "gd", "solver.method": "gd", "solver.max_iterations": 150},
    ],
}


def _suite(**changes):
    return suite_from_dict({**SUITE, **changes})


def _comparable(row):
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}


@pytest.fixture(scope="module")
def cluster():
    with Cluster(workers=2, dashboard="127.0.0.1:0") as c:
        yield c


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return run_suite(_suite(), out, workers=1, report=False)


def _address(cluster):
    return cluster.client.scheduler.address


def test_cluster_is_two_worker_processes_on_loopback(cluster):
    pids = cluster.pids()
    assert len(pids) == 2 and len(set(pids.values())) == 2
    assert os.getpid() not in pids.values()
    assert all(a.startswith("tcp://127.0.0.1:") for a in pids)


def test_cluster_rows_equal_serial_rows(serial, cluster, tmp_path):
    par = run_suite(_suite(), tmp_path, scheduler=_address(cluster), report=False)
    assert [r["id"] for r in par.rows] == [r["id"] for r in serial.rows]
    assert len(par.rows) == 12 and par.ran == 12
    assert [_comparable(r) for r in par.rows] == [_comparable(r) for r in serial.rows]
    # Some runs must have really run: a reached goal and a real iteration count.
    assert any(r["success"] for r in par.rows)
    assert all(r["status"] == "ok" for r in par.rows)
    # The parquet table holds the same values as the rows.
    table = read_parquet(tmp_path / "runs.parquet")
    assert [_comparable(r)["final_error"] for r in table] == [r["final_error"] for r in par.rows]
    assert [r["overrides"] for r in table] == [r["overrides"] for r in serial.rows]


def test_resume_runs_only_what_is_missing(serial, tmp_path):
    first = run_suite(_suite(), tmp_path, workers=1, limit=2, report=False)
    assert first.ran == 4
    journal = (tmp_path / RUNS).read_text().splitlines()
    # A sweep killed mid-write leaves a torn last line: that run is run again.
    (tmp_path / RUNS).write_text("\n".join(journal[:3]) + "\n" + journal[3][:20])
    again = run_suite(_suite(), tmp_path, workers=1, limit=3, report=False)
    assert again.ran == 3  # the torn run and scene 2's two runs
    assert [_comparable(r) for r in again.rows] == [_comparable(r) for r in serial.rows[:6]]
    done = run_suite(_suite(), tmp_path, workers=1, limit=3, report=False)
    assert done.ran == 0
    assert [r["wall_seconds"] for r in done.rows] == [r["wall_seconds"] for r in again.rows]


def test_resume_refuses_another_suites_folder(tmp_path):
    from newtonapf.errors import InputError

    run_suite(_suite(), tmp_path, workers=1, limit=1, report=False)
    with pytest.raises(InputError, match="--out: .* another suite"):
        run_suite(_suite(seed=8), tmp_path, workers=1, limit=1, report=False)


def test_killed_worker_loses_no_row(serial, cluster, tmp_path):
    pids = cluster.pids()
    killed = threading.Event()

    def kill_one(rows):
        if not killed.is_set():
            killed.set()
            os.kill(next(iter(pids.values())), signal.SIGKILL)

    par = run_suite(_suite(), tmp_path, scheduler=_address(cluster), on_rows=kill_one,
                    job=bench_jobs.slow, report=False)
    assert killed.is_set()
    assert set(cluster.pids().values()) != set(pids.values())  # one was really replaced
    assert [_comparable(r) for r in par.rows] == [_comparable(r) for r in serial.rows]


@pytest.mark.parametrize("where", ["serial", "cluster"])
def test_a_run_that_raises_is_a_failed_row(where, serial, cluster, tmp_path):
    kw = {"workers": 1} if where == "serial" else {"scheduler": _address(cluster)}
    res = run_suite(_suite(), tmp_path, job=bench_jobs.raising, report=False, **kw)
    bad = [r for r in res.rows if r["status"] != "ok"]
    assert [r["id"] for r in bad] == [bench_jobs.RAISES]
    assert bad[0]["status"] == "error" and "injected failure" in bad[0]["error"]
    assert bad[0]["success"] is False and bad[0]["label"] == "newton"
    good = [_comparable(r) for r in res.rows if r["id"] != bench_jobs.RAISES]
    assert good == [_comparable(r) for r in serial.rows if r["id"] != bench_jobs.RAISES]


def test_a_hung_run_is_cut_off_by_restarting_its_worker(serial, cluster, tmp_path):
    pids = set(cluster.pids().values())
    res = run_suite(_suite(timeout=2.0), tmp_path, scheduler=_address(cluster),
                    job=bench_jobs.hanging, grace=1.0, report=False)
    bad = [r for r in res.rows if r["status"] != "ok"]
    assert [(r["id"], r["status"]) for r in bad] == [(bench_jobs.HANGS, "timeout")]
    assert "worker restarted" in bad[0]["error"]
    assert set(cluster.pids().values()) != pids
    good = [_comparable(r) for r in res.rows if r["id"] != bench_jobs.HANGS]
    assert good == [_comparable(r) for r in serial.rows if r["id"] != bench_jobs.HANGS]
    # The journal has exactly one row per run: the hung one is not run twice.
    ids = [json.loads(line)["id"] for line in (tmp_path / RUNS).read_text().splitlines()]
    assert sorted(ids) == sorted(r["id"] for r in serial.rows)


def test_execute_gives_rows_in_job_order_from_any_batching(cluster):
    jobs = [Job(f"j{i}", i) for i in range(23)]
    for size in (1, 4, 23):
        rows = execute(jobs, _square, cluster=cluster, batch=size)
        assert [r["id"] for r in rows] == [j.id for j in jobs]
        assert [r["value"] for r in rows] == [i * i for i in range(23)]


def _square(i):
    return {"id": f"j{i}", "value": i * i}


def test_the_alpha_search_runs_on_the_same_machinery(cluster):
    from newtonapf.reproduce import alpha

    grid = (0.02,)
    here = alpha.search(workers=1, alphas=grid)
    there = alpha.search(scheduler=_address(cluster), alphas=grid)
    assert [r["id"] for r in here] == [f"{t}/{m}/0.02" for t in ("test1", "test2")
                                      for m in alpha.config.METHODS[t]]
    assert here == there
    assert {r["reason"] for r in here} <= {"goal", "settled", "stagnation", "blocked",
                                           "max_iterations"}
