"""Running many independent jobs: serially in this process, or on a Dask cluster.

Every batch in newtonapf goes through :func:`execute`: ``newtonapf bench`` and
``reproduce``'s alpha search. A job is an id, a picklable payload and a time limit; a
*job function* (a module-level function, so that workers import it by name) turns a
payload into a row (a flat dict). The executor guarantees one row per job:

- a job function that raises gives a row with ``status = "error"`` (made by the
  caller's ``fail_row``); it never stops the sweep;
- on a cluster, a job still running ``grace`` seconds past its time limit (a hang the
  job's own limit could not catch, e.g. inside compiled code) is recorded as
  ``status = "timeout"``, its worker process is restarted, and the rest of its batch is
  submitted again;
- a worker that dies costs nothing: Dask runs its batch again elsewhere, and job
  functions are deterministic, so the rows are those of a serial run.

Jobs are grouped into batches (tasks) of several jobs, so that Dask's per-task cost
(4-5 ms on a 2-core local cluster, measured by ``benchmarks/bench_dask.py``) stays
small next to the runs'. Rows reach ``on_rows`` as each batch finishes, in completion
order; callers sort them.
"""

from __future__ import annotations

import logging
import math
import os
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from newtonapf.errors import InputError
from newtonapf.interrupts import is_interrupt

Row = dict[str, Any]
JobFunction = Callable[[Any], Row]
FailRow = Callable[["Job", str, str], Row]
"""``fail_row(job, status, message)``: the row of a job that could not give its own."""

POLL_SECONDS = 0.05
"""How long the client sleeps when no batch has finished [s]."""

WATCH_SECONDS = 1.0
"""How often the client asks the workers which job they are running [s]."""

TASKS_PER_WORKER = 8
"""Batches per worker the jobs are split into (more balances better, fewer costs less)."""

MAX_BATCH = 25
"""Most jobs in one batch."""


@dataclass(frozen=True)
class Job:
    """One unit of work.

    Attributes:
        id: Unique id, the row's key.
        payload: The job function's argument (picklable: plain data, no built robots).
        timeout: Time limit [s]; None for none.
    """

    id: str
    payload: Any
    timeout: float | None = None


def default_fail_row(job: Job, status: str, message: str) -> Row:
    """``{"id", "status", "error"}``: the failure row when a caller gives no ``fail_row``."""
    return {"id": job.id, "status": status, "error": message}


def batch_size(n_jobs: int, workers: int) -> int:
    """Jobs per batch: :data:`TASKS_PER_WORKER` batches per worker, :data:`MAX_BATCH` at most."""
    return max(1, min(MAX_BATCH, math.ceil(n_jobs / (max(workers, 1) * TASKS_PER_WORKER))))


def batches(jobs: Sequence[Job], size: int) -> list[list[Job]]:
    """``jobs`` in consecutive batches of ``size`` (the last may be shorter)."""
    return [list(jobs[i:i + size]) for i in range(0, len(jobs), size)]


def error_message(e: Exception) -> str:
    """A job's exception as one line: type, message and the innermost frame.

    Raises:
        KeyboardInterrupt: When ``e`` is an interrupt that C code wrapped: the sweep
            stops, as on a plain Ctrl-C.
    """
    if is_interrupt(e):
        raise KeyboardInterrupt from e
    where = traceback.extract_tb(e.__traceback__)[-1]
    return f"{type(e).__name__}: {e} ({where.filename}:{where.lineno})"


def guarded(fn: JobFunction, job: Job, fail_row: FailRow) -> Row:
    """``fn(job.payload)``, or the failure row when it raises (KeyboardInterrupt passes)."""
    try:
        return fn(job.payload)
    except Exception as e:  # noqa: BLE001 - a job that raises is a row, not a crash
        return fail_row(job, "error", error_message(e))


# Worker side. ``_CURRENT`` is per worker process; each worker runs one job at a time.
_CURRENT: dict[str, tuple[str, float, float | None]] = {}


def run_batch(fn: JobFunction, jobs: list[Job], fail_row: FailRow) -> list[Row]:
    """Run a batch on a worker, publishing the job in progress for the client's watchdog."""
    rows = []
    try:
        for job in jobs:
            _CURRENT["job"] = (job.id, time.monotonic(), job.timeout)
            rows.append(guarded(fn, job, fail_row))
    finally:
        _CURRENT.pop("job", None)
    return rows


def current_job() -> tuple[str, float, float | None] | None:
    """On a worker: ``(job id, seconds it has run, its time limit)``, or None when idle."""
    cur = _CURRENT.get("job")
    if cur is None:
        return None
    return cur[0], time.monotonic() - cur[1], cur[2]


def worker_pid() -> int:
    """On a worker: its process id."""
    return os.getpid()


def worker_version() -> str:
    """On a worker: the newtonapf version it runs."""
    from newtonapf import __version__

    return __version__


class Cluster:
    """A Dask client: on a new loopback ``LocalCluster``, or on a running scheduler.

    Args:
        workers: Worker processes of a new local cluster (one thread each); None for
            the core count.
        scheduler: Address of a running scheduler (``tcp://host:8786``); then
            ``workers`` is ignored.
        dashboard: Address of a new local cluster's dashboard (``host:port``; port 0
            picks a free one).
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 dashboard: str = "127.0.0.1:8787") -> None:
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler is None:
            # A busy 8787 moves the dashboard to a free port; the address is printed anyway.
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            n = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=dashboard, silence_logs=logging.CRITICAL,
            )
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError) as e:
                raise InputError("--scheduler", f"cannot reach {scheduler}: {e}") from None
            self._check_versions()

    def _check_versions(self) -> None:
        """Refuse workers that run another newtonapf: their rows would not be this one's."""
        mine = worker_version()
        theirs = self.client.run(worker_version)
        other = {a: v for a, v in theirs.items() if v != mine}
        if other:
            self.client.close()
            address, version = next(iter(other.items()))
            raise InputError("--scheduler", f"worker {address} runs newtonapf {version}, "
                                            f"this is {mine}; install the same version there")

    @property
    def dashboard(self) -> str | None:
        """The dashboard's address, or None when the scheduler serves none."""
        try:
            return self.client.dashboard_link
        except Exception:  # noqa: BLE001 - no bokeh, or a scheduler without a dashboard
            return None

    @property
    def n_workers(self) -> int:
        """Workers connected now."""
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def pids(self) -> dict[str, int]:
        """Worker address -> process id."""
        return self.client.run(worker_pid)

    def close(self) -> None:
        """Close the client, and the local cluster if this made one.

        Workers that lose the scheduler while it shuts down log the closed connection;
        that is the shutdown itself, not news, so it is kept off the terminal.
        """
        log = logging.getLogger("distributed")
        level = log.level
        log.setLevel(logging.CRITICAL)
        try:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            log.setLevel(level)

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _run_serial(jobs: Iterable[Job], fn: JobFunction, fail_row: FailRow,
                on_rows: Callable[[list[Row]], None]) -> None:
    for job in jobs:
        on_rows([guarded(fn, job, fail_row)])


class _Sweep:
    """The client's loop over batches on a cluster, with the timeout watchdog."""

    def __init__(self, cluster: Cluster, fn: JobFunction, fail_row: FailRow,
                 on_rows: Callable[[list[Row]], None], grace: float) -> None:
        self.client = cluster.client
        self.fn, self.fail_row, self.on_rows, self.grace = fn, fail_row, on_rows, grace
        self.pending: dict[Any, list[Job]] = {}
        self.timed_out: set[str] = set()
        self.finished: Any = None  # distributed.as_completed over every future submitted

    def submit(self, batch: list[Job]) -> None:
        batch = [j for j in batch if j.id not in self.timed_out]
        if batch:
            f = self.client.submit(run_batch, self.fn, batch, self.fail_row, pure=False,
                                   key=f"newtonapf-{batch[0].id}-{time.monotonic_ns()}")
            self.pending[f] = batch
            if self.finished is not None:
                self.finished.add(f)

    def collect(self, done: Iterable[Any]) -> None:
        for f in done:
            batch = self.pending.pop(f, None)
            if batch is None:
                continue
            try:
                rows = f.result()
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: its workers kept dying
                rows = [self.fail_row(j, "error", f"{type(e).__name__}: {e}") for j in batch]
            self.on_rows([r for r in rows if r.get("id") not in self.timed_out])

    def watch(self) -> None:
        """Cut off a job past its limit: record it, restart its worker, resubmit its batch."""
        try:
            running = self.client.run(current_job, on_error="ignore")
        except Exception:  # noqa: BLE001 - a worker coming up or going down: next round
            return
        for address, cur in running.items():
            if cur is None:
                continue
            job_id, seconds, limit = cur
            if limit is None or seconds <= limit + self.grace or job_id in self.timed_out:
                continue
            hit = [(f, b) for f, b in self.pending.items() if any(j.id == job_id for j in b)]
            self.timed_out.add(job_id)
            for f, batch in hit:
                job = next(j for j in batch if j.id == job_id)
                self.on_rows([self.fail_row(job, "timeout",
                                            f"past its {limit:g} s limit; worker restarted")])
                del self.pending[f]
                f.cancel()
            try:
                self.client.restart_workers([address], raise_for_error=False)
            except Exception:  # noqa: BLE001 - no nanny: the worker keeps its hung thread
                logging.getLogger(__name__).warning("could not restart %s", address)
            for _f, batch in hit:
                self.submit(batch)

    def run(self, groups: list[list[Job]]) -> None:
        from distributed import as_completed

        for batch in groups:
            self.submit(batch)
        # One as_completed for the whole sweep: waiting on the pending list afresh after
        # each batch would cost the client O(tasks) per task, on the workers' cores.
        self.finished = as_completed(list(self.pending))
        last_watch = time.monotonic()
        while self.pending:
            done = self.finished.next_batch(block=False)
            if not done:
                time.sleep(POLL_SECONDS)
            self.collect(done)
            if time.monotonic() - last_watch >= WATCH_SECONDS:
                self.watch()
                last_watch = time.monotonic()


def execute(
    jobs: Sequence[Job],
    fn: JobFunction,
    *,
    cluster: Cluster | None = None,
    on_rows: Callable[[list[Row]], None] | None = None,
    fail_row: FailRow = default_fail_row,
    batch: int | None = None,
    grace: float = 5.0,
) -> list[Row]:
    """Run every job; one row each, in the order of ``jobs``.

    Args:
        jobs: The jobs, with unique ids.
        fn: The job function: a module-level function of the payload.
        cluster: Where to run them; None for serially in this process.
        on_rows: Called with each finished batch's rows, as they finish.
        fail_row: Makes the row of a job that raised or timed out.
        batch: Jobs per task; None for :func:`batch_size`.
        grace: Seconds past a job's limit before its worker is restarted.

    Returns:
        The rows, in job order.
    """
    rows: dict[str, Row] = {}

    def keep(new: list[Row]) -> None:
        for r in new:
            rows[r["id"]] = r
        if on_rows is not None:
            on_rows(new)

    if cluster is None:
        _run_serial(jobs, fn, fail_row, keep)
    else:
        size = batch or batch_size(len(jobs), max(cluster.n_workers, 1))
        _Sweep(cluster, fn, fail_row, keep, grace).run(batches(list(jobs), size))
    return [rows[j.id] for j in jobs]
