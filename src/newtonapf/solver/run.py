"""The run loop: step until the goal, the iteration limit, or stagnation."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.problem import Problem
from newtonapf.solver.newton import Damping
from newtonapf.solver.policies import (
    METHODS,
    POLICIES,
    Direction,
    paper_step,
    safeguarded_step,
)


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

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise UnknownNameError("solver.method", self.method, METHODS)
        if self.step not in POLICIES:
            raise UnknownNameError("solver.step", self.step, POLICIES)
        for key in ("alpha", "max_step", "tolerance", "orientation_tolerance", "settle_step",
                    "min_step", "stall_tol"):
            v = getattr(self, key)
            if isinstance(v, bool) or not (
                isinstance(v, (int, float)) and np.isfinite(v) and v > 0
            ):
                name = {"tolerance": "goal.tolerance",
                        "orientation_tolerance": "goal.orientation_tolerance"}.get(key)
                raise InputError(name or f"solver.{key}", f"must be a finite number > 0, got {v}")
        if isinstance(self.beta, bool) or not (0.0 <= self.beta < 1.0):
            raise InputError("solver.beta", f"must be in [0, 1), got {self.beta}")
        for key in ("max_iterations", "stall_window"):
            v = getattr(self, key)
            if isinstance(v, bool) or not (isinstance(v, int) and v >= 1):
                raise InputError(f"solver.{key}", f"must be an integer >= 1, got {v}")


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
        reason: ``goal`` | ``settled`` | ``stagnation`` | ``blocked`` | ``max_iterations``.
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
        safety_cuts: Step halvings forced by the continuous collision check.
        goal_iteration: First iteration within the tolerance, or -1.
        seconds_per_iteration: Mean wall time of one loop iteration, start-up excluded [s].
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
    safety_cuts: int
    goal_iteration: int
    seconds_per_iteration: float
    goal: np.ndarray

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


Progress = Callable[[int, float], None]


def solve(
    problem: Problem,
    q0: np.ndarray,
    settings: SolverSettings | None = None,
    progress: Progress | None = None,
) -> PlanResult:
    """Minimise the potential from ``q0`` with the chosen method and step policy.

    Args:
        problem: The problem.
        q0: (nq,) start configuration [rad]; must be clear of every forbidden zone.
        settings: Solver settings; defaults when None.
        progress: Optional callback ``(iteration, error [m])`` called every 500 steps.

    Returns:
        The recorded run. It never contains a NaN and never a configuration inside a
        forbidden zone or outside a joint limit.

    Raises:
        CollisionAtStartError: When ``q0`` is already inside a forbidden zone.
    """
    s = settings or SolverSettings()
    ev = problem.check_start(q0)
    goal = problem.attraction.goal
    direction = Direction(s.method, s.damping or default_damping(s.step), s.beta)
    rec: dict[str, list] = {
        k: [] for k in ("q", "p", "u", "cl", "cll", "cs", "jm", "ang", "dq", "lam")
    }

    def at_goal(ev) -> tuple[float, bool]:
        pos, ang = problem.goal_error(ev.state)
        rec["ang"].append(ang)
        return pos, pos < s.tolerance and ang < s.orientation_tolerance

    def record(ev, dq_norm, lam):
        c = ev.clearance
        rec["q"].append(np.array(ev.state.q))
        rec["p"].append(np.array(ev.state.p_world_ee))
        rec["u"].append(ev.value)
        rec["cl"].append(c.links)
        rec["cll"].append(c.pairs[-1].copy())
        rec["cs"].append(float(c.self_pairs.min()) if c.self_pairs.size else np.inf)
        rec["jm"].append(float(c.joints.min()) if c.joints.size else np.inf)
        rec["dq"].append(dq_norm)
        rec["lam"].append(lam)

    record(ev, 0.0, 0.0)
    error, reached = at_goal(ev)
    goal_iteration = 0 if reached else -1
    reason = "goal" if goal_iteration == 0 and s.stop_at_goal else "max_iterations"
    # Stagnation: the lowest potential, sampled every stall_window iterations.
    best = mark = ev.value
    mark_at, safety_cuts, it = 0, 0, 0
    start = time.perf_counter()
    while reason == "max_iterations" and it < s.max_iterations:
        model = problem.model(ev, hessian=s.method == "newton")
        if s.step == "paper":
            out = paper_step(problem, ev, model, direction, s.alpha)
        else:
            out = safeguarded_step(problem, ev, model, direction, s.max_step)
        safety_cuts += out.safety_cuts
        if not out.accepted:
            reason = "stagnation" if s.step == "safeguarded" else "blocked"
            if not np.any(model.g):
                reason = "stagnation"
            break
        it += 1
        ev = out.end
        norm = float(np.linalg.norm(out.dq))
        record(ev, norm, out.damping)
        error, reached = at_goal(ev)
        if reached and goal_iteration < 0:
            goal_iteration = it
        if progress is not None and it % 500 == 0:
            progress(it, error)
        if goal_iteration >= 0 and s.stop_at_goal:
            reason = "goal"
        elif goal_iteration >= 0 and norm < s.settle_step:
            reason = "settled"
        elif s.step == "safeguarded" and norm < s.min_step:
            reason = "stagnation"
        else:
            best = min(best, ev.value)
            if it - mark_at >= s.stall_window:
                if best > mark - s.stall_tol * max(abs(mark), 1e-12):
                    reason = "stagnation"
                mark, mark_at = best, it
    elapsed = time.perf_counter() - start
    return PlanResult(
        converged=goal_iteration >= 0 and reached,
        reason=reason,
        iterations=it,
        q=np.array(rec["q"]),
        p_ee=np.array(rec["p"]),
        potential=np.array(rec["u"]),
        clearance_links=np.array(rec["cl"]),
        clearance_last_link=np.array(rec["cll"]),
        clearance_self=np.array(rec["cs"]),
        joint_margin=np.array(rec["jm"]),
        orientation_error=np.array(rec["ang"]),
        step_norm=np.array(rec["dq"]),
        damping=np.array(rec["lam"]),
        safety_cuts=safety_cuts,
        goal_iteration=goal_iteration,
        seconds_per_iteration=elapsed / it if it else 0.0,
        goal=np.array(goal),
    )
