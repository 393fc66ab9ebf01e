"""Which configurations and straight joint motions the global planner may use.

A configuration is valid when :attr:`newtonapf.problem.Clearance.safe` holds there: every
link/obstacle pair outside ``rho0``, every self pair outside its own ``rho0``, every
joint inside its limits (and outside the joint-limit barrier's pole). This is the
compiled clearance when the problem has kernels.

A motion ``q_a -> q_b`` is valid when the continuous step check
(:func:`newtonapf.solver.safety.step_is_safe`) proves the whole straight segment clear.
Sampling a segment at discrete steps is not enough: it can jump the thin forbidden zone
around a point obstacle.

With compiled kernels each question is one call (:mod:`newtonapf.kernels.validity`):
the same distances and the same algorithm, without an
:class:`~newtonapf.problem.Evaluation` built per query. On Test 1's fallback a motion
check cost about 330 us through the evaluations, most of it Python.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.safety import step_is_safe

MOTION_EVALS = 64
"""Distance queries one motion check may make before it reports the motion unsafe.

As for a solver step. A motion that creeps up to a forbidden zone uses them all; a
clear 0.5 rad edge of a 20-link planar arm among 15 circles needed about 30 (90th
percentile 46).
"""

CACHE_SIZE = 256
"""Evaluations kept for reuse: a motion usually starts at a state just checked."""


class ConfigurationChecker:
    """State and motion validity of one problem, with counters.

    Not thread-safe: it evaluates its problem, whose kernels keep scratch state. Each
    planning thread needs its own problem (see :mod:`newtonapf.planning.snapshot`).

    Args:
        problem: The problem; its obstacles must not move while the checker is in use.
        max_evals: Distance queries one motion check may make (see :data:`MOTION_EVALS`).

    Attributes:
        states: State checks made.
        motions: Motion checks made.
    """

    def __init__(self, problem: Problem, max_evals: int = MOTION_EVALS) -> None:
        self.problem = problem
        self.max_evals = int(max_evals)
        self.states = 0
        self.motions = 0
        self._cache: OrderedDict[bytes, Evaluation] = OrderedDict()
        kernel = getattr(problem, "_kernel", None)
        self._compiled = kernel if hasattr(kernel, "motion_valid") else None

    def evaluation(self, q: np.ndarray) -> Evaluation:
        """The clearances at ``q`` (nq,) [rad], from the cache when just computed."""
        key = q.tobytes()
        ev = self._cache.get(key)
        if ev is None:
            ev = self.problem.evaluate(q, value=False)
            self._remember(key, ev)
        else:
            self._cache.move_to_end(key)
        return ev

    def _remember(self, key: bytes, ev: Evaluation) -> None:
        self._cache[key] = ev
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)

    def is_valid(self, q: np.ndarray) -> bool:
        """Whether ``q`` (nq,) [rad] is clear of every forbidden zone and joint limit."""
        self.states += 1
        if self._compiled is not None:
            return self._compiled.state_valid(q)
        return bool(self.evaluation(q).clearance.safe)

    def motion_is_valid(self, q_a: np.ndarray, q_b: np.ndarray) -> bool:
        """Whether the straight joint segment from ``q_a`` to ``q_b`` (nq,) [rad] is clear.

        Both ends must be valid; the segment is proved clear by the continuous check.
        Before it, the end and the midpoint are measured: a motion that ends, or passes
        through the middle of, a forbidden zone is refused in one or two queries,
        where the conservative advancement would creep up to the zone's edge first.
        Only the continuous check can accept a motion.
        """
        self.motions += 1
        if self._compiled is not None:
            return self._compiled.motion_valid(q_a, q_b, self.max_evals)[0]
        start = self.evaluation(q_a)
        if not start.clearance.safe:
            return False
        dq = q_b - q_a
        if not np.any(dq):
            return True
        if not self.evaluation(q_b).clearance.safe:
            return False
        if not self.problem.evaluate(q_a + 0.5 * dq, value=False).clearance.safe:
            return False
        safe, end, _ = step_is_safe(self.problem, start, dq, self.max_evals)
        if safe and end is not None:
            # The end point is measured at q_a + dq, which may differ from q_b in the
            # last bit; cache it under q_b only when it is exactly q_b.
            if np.array_equal(end.state.q, q_b):
                self._remember(q_b.tobytes(), end)
        return bool(safe)
