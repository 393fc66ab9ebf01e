"""Global plans on a worker thread, in snapshots of a moving world, never blocking the caller.

A real-time loop cannot wait for a sampling planner. :class:`BackgroundPlanner` takes a
start and a :class:`~newtonapf.planning.snapshot.WorldSnapshot` (copies of the obstacles'
positions and of the goal, taken on the caller's thread in microseconds), returns a
:class:`PlanFuture` at once, and plans on its own thread in a problem of its own: the
live world and its kernels are never read off the caller's thread.

A new request replaces the one before: a pending one never runs, a running one is told
to stop at its next check (its future ends cancelled). A plan's result depends on its
inputs and ``solver.seed`` only (see :mod:`newtonapf.planning.ompl_query` for why OMPL
queries of several threads take turns), unless the budget ``solver.global_time`` runs
out first.

The worker shares the interpreter's GIL with the caller: the planner's validity checks
are Python callbacks. The caller keeps running, but may wait up to the interpreter's
switch interval (``sys.getswitchinterval()``, 5 ms by default) each time it needs the
GIL while a plan runs.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import CancelledError
from concurrent.futures import TimeoutError as FutureTimeoutError

import numpy as np

from newtonapf.errors import InputError
from newtonapf.planning.global_plan import GlobalPath, plan_path
from newtonapf.planning.snapshot import WorldSnapshot
from newtonapf.problem import Problem
from newtonapf.solver.run import SolverSettings

_PENDING, _RUNNING, _DONE, _CANCELLED = "pending", "running", "done", "cancelled"


class PlanFuture:
    """The result of one background plan, when it is there (like ``concurrent.futures.Future``).

    Every method is thread-safe.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._state = _PENDING
        self._stop = threading.Event()
        self._result: GlobalPath | None = None
        self._error: BaseException | None = None

    def cancel(self) -> bool:
        """Ask the plan to stop; False when it had already finished.

        A pending plan never runs; a running one stops at its next check, and its
        future then ends cancelled.
        """
        with self._cond:
            if self._state in (_DONE, _CANCELLED):
                return self._state == _CANCELLED
            self._stop.set()
            if self._state == _PENDING:
                self._state = _CANCELLED
                self._cond.notify_all()
            return True

    def cancelled(self) -> bool:
        """Whether the plan was cancelled (and has stopped)."""
        with self._cond:
            return self._state == _CANCELLED

    def running(self) -> bool:
        """Whether the worker is planning it now."""
        with self._cond:
            return self._state == _RUNNING

    def done(self) -> bool:
        """Whether it finished, failed or was cancelled: :meth:`result` will not wait."""
        with self._cond:
            return self._state in (_DONE, _CANCELLED)

    def result(self, timeout: float | None = None) -> GlobalPath:
        """The plan, waiting for it at most ``timeout`` seconds (None: as long as needed).

        Raises:
            concurrent.futures.CancelledError: When it was cancelled.
            concurrent.futures.TimeoutError: When it is not done in time.
            Exception: Whatever the planner raised.
        """
        with self._cond:
            if not self._cond.wait_for(lambda: self._state in (_DONE, _CANCELLED), timeout):
                raise FutureTimeoutError()
            if self._state == _CANCELLED:
                raise CancelledError()
            if self._error is not None or self._result is None:
                raise self._error or RuntimeError("the plan ended without a result")
            return self._result

    # -- the worker's side ----------------------------------------------------------

    def _start(self) -> bool:
        with self._cond:
            if self._state != _PENDING:
                return False
            self._state = _RUNNING
            return True

    def _finish(self, result: GlobalPath | None, error: BaseException | None) -> None:
        with self._cond:
            if self._stop.is_set() or (result is not None and result.reason == "cancelled"):
                self._state = _CANCELLED
            else:
                self._state = _DONE
                self._result, self._error = result, error
            self._cond.notify_all()


class BackgroundPlanner:
    """Plans global routes on one worker thread, each in a snapshot of the world.

    Args:
        make_problem: Builds the worker's own problem, the same scene as the caller's
            (robot, obstacle kinds and count, fields); called once, on the worker
            thread. For a scene file: ``lambda: load_scene(path).problem``; for a table:
            ``lambda: scene_from_dict(table).problem``.
        settings: The planner's settings (``global_planner``, ``global_time``, ``seed``,
            the goal tolerances, ``max_step``).
        blocked_goal: Give up at once a goal that is blocked in the snapshot (see
            :data:`~newtonapf.planning.global_plan.BLOCKED_GOAL`): beside a moving world
            the caller asks again in a later snapshot. False plans on until the budget.

    Use it as a context manager, or call :meth:`close`.
    """

    def __init__(self, make_problem: Callable[[], Problem], settings: SolverSettings,
                 blocked_goal: bool = True) -> None:
        self._make_problem = make_problem
        self.settings = settings
        self.blocked_goal = bool(blocked_goal)
        self._cond = threading.Condition()
        self._next: tuple[np.ndarray, WorldSnapshot, PlanFuture] | None = None
        self._current: PlanFuture | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="newtonapf-planner", daemon=True)
        self._thread.start()

    def submit(self, start: np.ndarray, snapshot: WorldSnapshot) -> PlanFuture:
        """Plan from ``start`` in ``snapshot``, replacing any earlier request; returns at once.

        Args:
            start: (nq,) the start [rad], or (T, nq) a clear route from it (see
                :func:`~newtonapf.planning.global_plan.plan_path`); copied.
            snapshot: Where the obstacles and the goal are
                (:meth:`WorldSnapshot.take` of the live problem, on the caller's thread).

        Raises:
            InputError: After :meth:`close`.
        """
        future = PlanFuture()
        start = np.array(start, dtype=float)
        with self._cond:
            if self._closed:
                raise InputError("BackgroundPlanner", "is closed")
            for old in (self._current, self._next[2] if self._next else None):
                if old is not None:
                    old.cancel()
            self._next = (start, snapshot, future)
            self._cond.notify_all()
        return future

    def close(self, wait: bool = True) -> None:
        """Cancel what is pending or running and stop the worker.

        Args:
            wait: Wait until the worker has stopped (a running plan stops at its next
                check).
        """
        with self._cond:
            self._closed = True
            for old in (self._current, self._next[2] if self._next else None):
                if old is not None:
                    old.cancel()
            self._next = None
            self._cond.notify_all()
        if wait:
            self._thread.join()

    def __enter__(self) -> BackgroundPlanner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _work(self) -> None:
        problem: Problem | None = None
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or self._next is not None)
                if self._next is None:
                    return  # closed
                start, snapshot, future = self._next
                self._next = None
                self._current = future
            if not future._start():
                continue  # cancelled while pending
            result, error = None, None
            try:
                if problem is None:
                    problem = self._make_problem()
                snapshot.apply(problem)
                result = plan_path(problem, start, self.settings, stop=future._stop.is_set,
                                   blocked_goal=self.blocked_goal)
            except Exception as e:  # noqa: BLE001 - handed to the caller by result()
                error = e
            future._finish(result, error)
            with self._cond:
                self._current = None
