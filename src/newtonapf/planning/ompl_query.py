"""One OMPL query in configuration space: start, goal configurations, a path or none.

OMPL's Python bindings (PyPI ``ompl`` 2.x, nanobind) are imported here and nowhere else.
The state space is a box of joint angles (:class:`ompl.base.RealVectorStateSpace`); the
state validity checker and the motion validator are those of a
:class:`~newtonapf.planning.validity.ConfigurationChecker`: the compiled clearance, and
the continuous step check for every straight segment, OMPL's own simplifier included.

OMPL's random numbers and its log level are process-wide: every RNG instance takes its
seed from one generator, in the order the instances are made. A query therefore holds
:data:`OMPL_LOCK` from seeding to its last OMPL call, so that two threads never make
RNG instances in between each other's: a query's path then depends on its seed and its
inputs only. (The validity callbacks run Python, under the GIL, so two OMPL queries in
two threads could not run in parallel anyway.) ``prm`` grows its roadmap on a thread of
its own, so its result also depends on timing.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from newtonapf.planning.budget import Budget
from newtonapf.planning.validity import ConfigurationChecker

OMPL_LOCK = threading.RLock()
"""Held by every OMPL query from seeding to its last OMPL call (see the module doc)."""

_MODULES: tuple[Any, Any, Any] | None = None
_VALIDATOR: type | None = None


def ompl_modules() -> tuple[Any, Any, Any]:
    """``(ompl.base, ompl.geometric, ompl.util)``, imported once."""
    global _MODULES
    if _MODULES is None:
        import ompl.base as ob
        import ompl.geometric as og
        import ompl.util as ou

        _MODULES = (ob, og, ou)
    return _MODULES


def _validator_class() -> type:
    """A :class:`ompl.base.MotionValidator` that calls a Python function (made once)."""
    global _VALIDATOR
    if _VALIDATOR is None:
        ob = ompl_modules()[0]

        class ContinuousMotionValidator(ob.MotionValidator):
            """OMPL's motion check, answered by a Python callable ``check(a, b)``."""

            def __init__(self, si: Any, check: Callable[[Any, Any], bool]) -> None:
                super().__init__(si)
                self._check = check

            def checkMotion(self, a: Any, b: Any) -> bool:  # noqa: N802 - OMPL's name
                """Whether the straight motion from state ``a`` to state ``b`` is valid."""
                return self._check(a, b)

        _VALIDATOR = ContinuousMotionValidator
    return _VALIDATOR


def ompl_seed(seed: int) -> int:
    """OMPL's seed for ``solver.seed``: in [1, 2^32 - 1] (OMPL refuses 0)."""
    return int(seed) % 0xFFFFFFFF + 1


PRM_SLICE = 0.05
"""Seconds of one ``prm`` solve call; between two, the query checks its limits."""

SATISFIED = 1e300
"""The optimisation objective's cost threshold [rad]: any path's length is below it."""

RANGE = 0.5
"""Longest edge RRTConnect and AORRTC add [rad].

The continuous check of a joint motion needs more distance queries the longer the
motion (its bound on how fast a link moves grows with it); with OMPL's default range,
a fifth of the state space's extent (about 5 rad for a 15-joint arm), nearly every
edge runs out of queries and is refused.
"""


_PLANNERS = {
    "rrtconnect": ("RRTConnect", True), "aorrtc": ("AORRTC", True),
    "bitstar": ("BITstar", False), "prm": ("PRM", False),
}
"""``solver.global_planner`` -> (OMPL's class in ``ompl.geometric``, takes :data:`RANGE`)."""


def _planner(og: Any, si: Any, name: str) -> Any:
    cls, ranged = _PLANNERS[name]  # SolverSettings checked the name
    planner = getattr(og, cls)(si)
    if ranged:
        planner.setRange(RANGE)
    return planner


def _solve_prm(
    ob: Any, si: Any, pdef: Any, plan: Any, goals: Sequence[np.ndarray],
    over: Callable[[], bool], budget: Budget,
) -> None:
    """PRM's query, one goal configuration at a time, on a growing roadmap.

    PRM checks for a solution on a thread of its own, which evaluates the termination
    condition and connects any goal state not yet in the roadmap: with Python
    callbacks, that thread would wait for the GIL that ``solve`` holds. So each call
    gets OMPL's own timed condition (a short slice of wall time) and exactly one goal
    state, which ``solve`` connects on this thread; the roadmap is kept from slice to
    slice, and the goals take turns.
    """
    nq = si.getStateDimension()
    k = 0
    while not over():
        plan.clearQuery()
        goal = ob.GoalState(si)
        st = si.allocState()
        st[0:nq] = [float(v) for v in goals[k % len(goals)]]
        goal.setState(st)
        pdef.setGoal(goal)
        k += 1
        plan.solve(max(min(PRM_SLICE, budget.remaining()), 1e-3))


@dataclass(frozen=True)
class QueryResult:
    """What one OMPL query found.

    Attributes:
        path: (K, nq) the planner's path, a start to a goal configuration [rad]; None
            when it found no exact solution.
        simplified: (K', nq) the same after OMPL's simplifier; None without a path.
        checks: Motion checks made (the planner's and the simplifier's).
        planner: OMPL's own name of the planner that ran (``RRTConnect``, ``kBITstar``,
            ``AORRTC``, ``PRM``).
    """

    path: np.ndarray | None
    simplified: np.ndarray | None
    checks: int
    planner: str


class _Callbacks:
    """The validity callbacks OMPL calls, which never let an exception into C++.

    An exception (a KeyboardInterrupt from a signal handler, say) is kept and makes the
    termination condition fire; :func:`query` raises it again once OMPL has returned.
    """

    def __init__(self, checker: ConfigurationChecker, nq: int) -> None:
        self.checker = checker
        self.nq = nq
        self.error: BaseException | None = None

    def q(self, state: Any) -> np.ndarray:
        return np.array(state[0:self.nq], dtype=float)

    def state(self, state: Any) -> bool:
        if self.error is not None:
            return False
        try:
            return self.checker.is_valid(self.q(state))
        except BaseException as e:  # noqa: BLE001 - re-raised after OMPL returns
            self.error = e
            return False

    def motion(self, a: Any, b: Any) -> bool:
        if self.error is not None:
            return False
        try:
            return self.checker.motion_is_valid(self.q(a), self.q(b))
        except BaseException as e:  # noqa: BLE001 - re-raised after OMPL returns
            self.error = e
            return False


def query(
    checker: ConfigurationChecker,
    lower: np.ndarray,
    upper: np.ndarray,
    starts: Sequence[np.ndarray],
    goals: Sequence[np.ndarray],
    planner: str,
    seed: int,
    budget: Budget,
    max_checks: int | None = None,
    stop: Callable[[], bool] | None = None,
    simplify: bool = True,
) -> QueryResult:
    """Plan from any of ``starts`` to any of ``goals`` with one OMPL planner, then simplify.

    Args:
        checker: Validity of states and motions.
        lower: (nq,) lower bounds of the state space [rad].
        upper: (nq,) upper bounds [rad]; every state involved must lie in the box.
        starts: Start configurations, each (nq,) [rad] and valid; the path begins at
            one of them.
        goals: Valid goal configurations, each (nq,) [rad]; OMPL gets them all
            (``GoalStates``) and grows towards them as it needs.
        planner: ``rrtconnect`` | ``bitstar`` | ``aorrtc`` | ``prm``. The asymptotically
            optimal ones stop at their first solution (the cost threshold is infinite):
            the path is shortened afterwards, and the budget stays a limit.
        seed: ``solver.seed``.
        budget: The CPU time left for planning and simplifying.
        max_checks: Motion checks after which the planner gives up (a limit that does
            not depend on the machine's speed); None for none. The simplifier has no
            such limit.
        stop: Called now and then; True stops the query (a cancelled plan).
        simplify: Run OMPL's simplifier (shortcuts, B-spline smoothing, vertex
            reduction), every change checked by the motion validator.

    Returns:
        The paths found, or ``path = None``.
    """
    ob, og, ou = ompl_modules()
    nq = int(starts[0].shape[0])
    cb = _Callbacks(checker, nq)
    first = checker.motions

    def ended() -> bool:
        if cb.error is not None or budget.spent():
            return True
        return stop is not None and bool(stop())

    solved: list[Any] = []  # the problem definition, once made

    def over() -> bool:
        # Stop at the first exact solution: the anytime planners would otherwise spend
        # the whole budget improving a path that is shortened afterwards anyway.
        if solved and solved[0].hasExactSolution():
            return True
        if max_checks is not None and checker.motions - first >= max_checks:
            return True
        return ended()

    def states(path: Any) -> np.ndarray:
        return np.array([cb.q(path.getState(i)) for i in range(path.getStateCount())])

    with OMPL_LOCK:
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)
        try:
            ou.RNG.setSeed(ompl_seed(seed))
            space = ob.RealVectorStateSpace(nq)
            bounds = ob.RealVectorBounds(nq)
            for j in range(nq):
                bounds.setLow(j, float(lower[j]))
                bounds.setHigh(j, float(upper[j]))
            space.setBounds(bounds)
            si = ob.SpaceInformation(space)
            si.setStateValidityChecker(cb.state)
            validator = _validator_class()(si, cb.motion)
            si.setMotionValidator(validator)
            si.setup()
            pdef = ob.ProblemDefinition(si)
            solved.append(pdef)
            for q in starts:
                s0 = si.allocState()
                s0[0:nq] = [float(v) for v in q]
                pdef.addStartState(s0)
            goal = ob.GoalStates(si)
            for g in goals:
                st = si.allocState()
                st[0:nq] = [float(v) for v in g]
                goal.addState(st)
            pdef.setGoal(goal)
            objective = ob.PathLengthOptimizationObjective(si)
            # Any solution satisfies it (an infinite threshold would be met before the
            # first solution, by the infinite cost of none).
            objective.setCostThreshold(ob.Cost(SATISFIED))
            pdef.setOptimizationObjective(objective)
            plan = _planner(og, si, planner)
            plan.setProblemDefinition(pdef)
            plan.setup()
            if planner == "prm":
                _solve_prm(ob, si, pdef, plan, goals, over, budget)
            else:
                plan.solve(ob.PlannerTerminationCondition(over))
            if cb.error is not None:
                raise cb.error
            name = plan.getName()
            if not pdef.hasExactSolution():
                return QueryResult(None, None, checker.motions - first, name)
            solution = pdef.getSolutionPath()
            path = states(solution)
            simplified = path
            if simplify:
                simplifier = og.PathSimplifier(si)
                simplifier.simplify(solution, ob.PlannerTerminationCondition(ended))
                if cb.error is not None:
                    raise cb.error
                simplified = states(solution)
            return QueryResult(path, simplified, checker.motions - first, name)
        finally:
            ou.setLogLevel(level)
