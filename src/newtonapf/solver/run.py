"""The run loop: step until the goal, the iteration limit, or stagnation."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from newtonapf.checks import check_goal_reachable
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.interrupts import is_interrupt
from newtonapf.planning.choices import FALLBACKS, PLANNERS, require_ompl
from newtonapf.problem import Evaluation, Problem
from newtonapf.solver.directions import METHODS, make_direction
from newtonapf.solver.newton import Damping
from newtonapf.solver.policies import POLICIES, PaperStep, SafeguardedStep, StepPolicy
from newtonapf.solver.recorder import Recorder
from newtonapf.solver.stepper import NumericalError, Stepper

_NOT_SCENE_KEYS = ("tolerance", "orientation_tolerance")
"""Settings whose errors name ``SolverSettings.<name>``: the scene gives them elsewhere."""


@dataclass(frozen=True)
class SolverSettings:
    """How to minimise the potential. Every field has a default that works unseen.

    Attributes:
        method: ``newton`` | ``gd`` | ``momentum``.
        step: ``safeguarded`` | ``paper``.
        alpha: Fixed step length of the ``paper`` policy [rad].
        max_step: Largest joint move of one ``safeguarded`` step [rad].
        beta: Momentum coefficient.
        damping: Newton's damping rule; None picks the policy's default (see
            :func:`default_damping`).
        tolerance: Goal tolerance on ``|x_ef - x_goal|`` [m].
        orientation_tolerance: Goal tolerance on the rotation angle of the goal frame
            from its goal orientation [rad]; used only with an orientation goal.
        max_iterations: Iteration limit.
        stop_at_goal: Stop at the tolerance; when False, run on until the step settles.
        settle_step: Step norm [rad] below which a run that passed the tolerance has
            settled at the minimum.
        min_step: Step norm [rad] below which a safeguarded step has vanished
            (stagnation when not at the goal).
        stall_window: Stagnation when, over this many iterations, the lowest potential
            seen has dropped by less than ``stall_tol`` relative: the run is at a local
            minimum (or an unreachable goal) or creeping towards one.
        stall_tol: See ``stall_window``.
        fallback: ``none`` | ``ompl``: when the run stalls (``stagnation`` or
            ``blocked``) or reaches ``max_iterations``, plan a path in configuration
            space with OMPL instead (see :mod:`newtonapf.planning`).
        global_planner: The fallback's OMPL planner: ``rrtconnect`` | ``bitstar`` |
            ``aorrtc`` | ``prm``.
        global_time: The fallback's budget, goal configurations and planning together:
            CPU time of the thread that plans [s] (see :mod:`newtonapf.planning.budget`).
        seed: Seed of the fallback's random numbers (OMPL's and the goal
            configurations' starts): the same seed plans the same path.
    """

    method: str = "newton"
    step: str = "safeguarded"
    alpha: float = 0.02
    max_step: float = 0.2
    beta: float = 0.9
    damping: Damping | None = None
    tolerance: float = 0.01
    orientation_tolerance: float = 0.02
    max_iterations: int = 2000
    stop_at_goal: bool = True
    settle_step: float = 1e-8
    min_step: float = 1e-12
    stall_window: int = 200
    stall_tol: float = 1e-6
    fallback: str = "none"
    global_planner: str = "rrtconnect"
    global_time: float = 10.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise UnknownNameError("solver.method", self.method, METHODS)
        if self.step not in POLICIES:
            raise UnknownNameError("solver.step", self.step, POLICIES)
        for key in ("alpha", "max_step", "tolerance", "orientation_tolerance", "settle_step",
                    "min_step", "stall_tol", "global_time"):
            v = getattr(self, key)
            if isinstance(v, bool) or not (
                isinstance(v, (int, float)) and np.isfinite(v) and v > 0
            ):
                # Not [solver] keys: the scene's builder names its own (goal.tolerance).
                name = f"SolverSettings.{key}" if key in _NOT_SCENE_KEYS else f"solver.{key}"
                raise InputError(name, f"must be a finite number > 0, got {v}")
        for key in ("alpha", "max_step"):
            # A joint step beyond half a turn has no physical meaning.
            if getattr(self, key) > np.pi:
                raise InputError(
                    f"solver.{key}", f"must be at most pi [rad], got {getattr(self, key)}"
                )
        if isinstance(self.beta, bool) or not (0.0 <= self.beta < 1.0):
            raise InputError("solver.beta", f"must be in [0, 1), got {self.beta}")
        for key in ("max_iterations", "stall_window"):
            v = getattr(self, key)
            if isinstance(v, bool) or not (isinstance(v, int) and v >= 1):
                raise InputError(f"solver.{key}", f"must be an integer >= 1, got {v}")
        if isinstance(self.seed, bool) or not (isinstance(self.seed, int) and self.seed >= 0):
            raise InputError("solver.seed", f"must be an integer >= 0, got {self.seed}")
        if self.fallback not in FALLBACKS:
            raise UnknownNameError("solver.fallback", self.fallback, FALLBACKS)
        if self.global_planner not in PLANNERS:
            raise UnknownNameError("solver.global_planner", self.global_planner, PLANNERS)
        if self.fallback == "ompl":
            require_ompl("solver.fallback")


def default_damping(step: str) -> Damping:
    """The damping each step policy uses unless told otherwise.

    Under ``paper`` the step length is fixed, so damping only shapes the direction; the
    damped-least-squares term (``lambda_max = 0.2``) keeps it well defined where H is
    near-singular on the span of g, e.g. the stretched start pose, as the paper's rule
    intends. Under ``safeguarded`` the cap and the line search control the length, so
    any damping beyond the positive-definite shift only slows the final convergence:
    ``lambda_max = 0``.
    """
    return Damping(lambda_max=0.2) if step == "paper" else Damping(lambda_max=0.0)


@dataclass(frozen=True)
class PlanResult:
    """A run, with every iterate recorded (row 0 is the start).

    Attributes:
        converged: The end effector reached the goal tolerance.
        reason: ``goal`` | ``settled`` | ``stagnation`` | ``blocked`` | ``max_iterations``
            | ``interrupted`` (KeyboardInterrupt) | ``numerical_error`` | ``no_path_found``
            (the global fallback found no path within its budget).
        iterations: Steps taken.
        q: (T + 1, nq) configurations [rad].
        p_ee: (T + 1, d) end-effector positions [m].
        potential: (T + 1,) total potential [J].
        clearance_links: (T + 1, L) each link's minimum ``rho - rho0`` to any obstacle [m].
        clearance_last_link: (T + 1, M) ``rho - rho0`` of the last link to each obstacle [m].
        clearance_self: (T + 1,) minimum self-collision clearance [m] (inf with none).
        joint_margin: (T + 1,) smallest distance of any joint to its limit [rad].
        orientation_error: (T + 1,) rotation angle of the goal frame from its goal [rad]
            (zeros without an orientation goal).
        step_norm: (T + 1,) norm of the step that led to each iterate [rad] (0 first).
        damping: (T + 1,) Newton lambda used for each step (0 first and for gradients).
        cuts: (T + 1,) halvings of each step, for safety or for decrease (0 first),
            counted from the full (capped) trial step.
        checks: (T + 1,) continuous checks of trial steps (each a collision check of
            the path and, when clear, an evaluation at its end) made for each step (0
            first; the checks of a refused last step are not recorded).
        safety_cuts: Step halvings forced by the continuous collision check.
        goal_iteration: First iteration within the tolerance, or -1.
        seconds_per_iteration: Mean wall time of one loop iteration, start-up excluded [s].
        goal: (d,) the goal position [m].
        fallback_used: The local run stalled and the global fallback ran: the rows are
            then its path (see :mod:`newtonapf.planning.fallback`), or the local run's
            when it found none (``no_path_found``).
        global_planning_time: Wall time of the fallback [s]; None when it did not run.
        global_path_length: Joint-space length of the fallback's path, start to goal
            configuration [rad]; None without one.
        local_reason: The local run's own stop reason when the fallback ran, else None.
    """

    converged: bool
    reason: str
    iterations: int
    q: np.ndarray
    p_ee: np.ndarray
    potential: np.ndarray
    clearance_links: np.ndarray
    clearance_last_link: np.ndarray
    clearance_self: np.ndarray
    joint_margin: np.ndarray
    orientation_error: np.ndarray
    step_norm: np.ndarray
    damping: np.ndarray
    cuts: np.ndarray
    checks: np.ndarray
    safety_cuts: int
    goal_iteration: int
    seconds_per_iteration: float
    goal: np.ndarray
    fallback_used: bool = False
    global_planning_time: float | None = None
    global_path_length: float | None = None
    local_reason: str | None = None

    @property
    def final_error(self) -> float:
        """``|x_ef - x_goal|`` at the last iterate [m]."""
        return float(np.linalg.norm(self.p_ee[-1] - self.goal))

    @property
    def settle_iterations(self) -> int:
        """Iterations from first reaching the tolerance to settling; -1 if it did not."""
        if self.reason != "settled" or self.goal_iteration < 0:
            return -1
        return self.iterations - self.goal_iteration


@dataclass(frozen=True)
class ProgressReport:
    """How a run is going, for a progress display.

    Attributes:
        iteration: Steps taken so far.
        error: Position error of the goal frame [m].
        clearance: Smallest clearance ``rho - rho0`` at the current iterate [m].
        seconds_per_iteration: Mean wall time of one iteration so far [s].
        active_pairs: Obstacle and self pairs with closest points at the current iterate.
        elapsed: Wall time since the first iteration began [s].
    """

    iteration: int
    error: float
    clearance: float
    seconds_per_iteration: float
    active_pairs: int
    elapsed: float


Progress = Callable[[ProgressReport], None]

PROGRESS_PERIOD = 0.1
"""Seconds of wall time between two progress reports."""

FALLBACK_REASONS = ("stagnation", "blocked", "max_iterations")
"""Stop reasons of a local run short of the goal that start the global fallback."""

GLOBAL_FALLBACKS: dict[str, Callable[[Problem, PlanResult, SolverSettings], PlanResult]] = {}
"""``solver.fallback`` name -> what takes over a stalled run. Filled in by
:mod:`newtonapf.planning.fallback` when it is imported (``newtonapf.solver`` imports it),
so that this module does not import the planner that imports it."""


def make_policy(settings: SolverSettings) -> StepPolicy:
    """The step policy that ``settings`` names."""
    if settings.step == "paper":
        return PaperStep(settings.alpha)
    return SafeguardedStep(settings.max_step, settings.min_step)


def make_stepper(problem: Problem, settings: SolverSettings) -> Stepper:
    """The direction and policy of ``settings`` on ``problem``, ready to step."""
    direction = make_direction(
        settings.method, settings.damping or default_damping(settings.step), settings.beta
    )
    return Stepper(problem, direction, make_policy(settings))


class _Stall:
    """Stagnation by the stall window: the lowest potential, sampled every window."""

    def __init__(self, value: float, window: int, tol: float) -> None:
        self.best = self.mark = value
        self.mark_at = 0
        self.window = window
        self.tol = tol

    def stalled(self, it: int, value: float) -> bool:
        """Whether, over the last window, the lowest potential dropped by under ``tol``."""
        self.best = min(self.best, value)
        if it - self.mark_at < self.window:
            return False
        stalled = self.best > self.mark - self.tol * max(abs(self.mark), 1e-12)
        self.mark, self.mark_at = self.best, it
        return stalled


def _active_pairs(ev: Evaluation) -> int:
    return len(ev.prox.obstacle) + len(ev.prox.self_contacts)


def solve(
    problem: Problem,
    q0: np.ndarray,
    settings: SolverSettings | None = None,
    progress: Progress | None = None,
    check_goal: bool = True,
) -> PlanResult:
    """Minimise the potential from ``q0`` with the chosen method and step policy.

    A KeyboardInterrupt while solving ends the run cleanly with ``reason =
    "interrupted"``, and a numerical failure with ``reason = "numerical_error"``; both
    keep every iterate so far.

    Args:
        problem: The problem.
        q0: (nq,) start configuration [rad]; must be clear of every forbidden zone.
        settings: Solver settings; defaults when None.
        progress: Optional callback, given a :class:`ProgressReport` after the first
            iteration, then at most every :data:`PROGRESS_PERIOD` seconds, and at the end.
        check_goal: Refuse a goal that is provably out of reach before solving, as the
            scene loader does (the default). False solves anyway: the run goes as near
            as it can and ends by a stop rule (``stagnation``, ``max_iterations``).

    With ``settings.fallback = "ompl"``, a run that stalls or reaches the iteration
    limit hands over to the global fallback (:func:`newtonapf.planning.fallback.fall_back`),
    whose path replaces the recorded iterates.

    Returns:
        The recorded run. It never contains a NaN and never a configuration inside a
        forbidden zone or outside a joint limit.

    Raises:
        UnreachableGoalError: When the goal is provably out of reach (beyond the arm's
            reach, or so near an obstacle that the goal frame's link would be inside its
            forbidden zone; see :func:`newtonapf.checks.check_goal_reachable`), before
            anything is solved.
        CollisionAtStartError: When ``q0`` is already inside a forbidden zone.
    """
    s = settings or SolverSettings()
    if check_goal:
        check_goal_reachable(problem, s.tolerance)
    ev = problem.check_start(q0)
    stepper = make_stepper(problem, s)
    rec = Recorder()

    def at_goal(ev: Evaluation) -> tuple[float, float, bool]:
        pos, ang = problem.goal_error(ev.state)
        return pos, ang, pos < s.tolerance and ang < s.orientation_tolerance

    error, angle, reached = at_goal(ev)
    rec.record(ev, angle)
    goal_iteration = 0 if reached else -1
    reason = "goal" if goal_iteration == 0 and s.stop_at_goal else "max_iterations"
    stall = _Stall(ev.value, s.stall_window, s.stall_tol)
    safety_cuts, it = 0, 0
    start = last_report = time.perf_counter()

    def report(now: float) -> None:
        if progress is not None:
            progress(ProgressReport(
                it, error, ev.clearance.minimum, (now - start) / max(it, 1),
                _active_pairs(ev), now - start,
            ))

    try:
        with np.errstate(all="ignore"):
            while reason == "max_iterations" and it < s.max_iterations:
                out = stepper.step(ev)
                safety_cuts += out.safety_cuts
                if not out.accepted:
                    if goal_iteration >= 0:
                        reason = "settled"  # at the goal, and no step lowers u further
                    elif not np.any(out.model.g):
                        reason = "stagnation"
                    else:
                        reason = stepper.policy.refused
                    break
                it += 1
                ev = out.end
                norm = math.sqrt(float(out.dq @ out.dq))
                error, angle, reached = at_goal(ev)
                rec.record(ev, angle, norm, out.damping, out.cuts, out.checks)
                if reached and goal_iteration < 0:
                    goal_iteration = it
                if progress is not None:
                    now = time.perf_counter()
                    if it == 1 or now - last_report >= PROGRESS_PERIOD:
                        report(now)
                        last_report = now
                if goal_iteration >= 0 and s.stop_at_goal:
                    reason = "goal"
                elif goal_iteration >= 0 and norm < s.settle_step:
                    reason = "settled"
                elif norm < stepper.policy.min_step or stall.stalled(it, ev.value):
                    reason = "stagnation"
    except KeyboardInterrupt:
        reason = "interrupted"
    except SystemError as e:  # an interrupt inside numba's dispatcher comes wrapped
        if not is_interrupt(e):
            raise
        reason = "interrupted"
    except NumericalError:
        reason = "numerical_error"
    elapsed = time.perf_counter() - start
    report(time.perf_counter())
    result = PlanResult(
        converged=goal_iteration >= 0 and reached,
        reason=reason,
        iterations=len(rec) - 1,
        **rec.arrays(),
        safety_cuts=safety_cuts,
        goal_iteration=goal_iteration,
        seconds_per_iteration=elapsed / (len(rec) - 1) if len(rec) > 1 else 0.0,
        goal=np.array(problem.attraction.goal),
    )
    if s.fallback != "none" and reason in FALLBACK_REASONS and not result.converged:
        return GLOBAL_FALLBACKS[s.fallback](problem, result, s)
    return result
