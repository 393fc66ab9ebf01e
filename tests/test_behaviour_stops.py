"""How runs end: the stall window, ``blocked`` and ``settled``, through the public API.

Each test checks the stated cause from the recorded run itself (potentials, step
lengths, clearances), so a run that ends with the right word for the wrong reason fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from newtonapf import PlanResult, Problem, SolverSettings, solve
from newtonapf.fields import PositionAttraction
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.solver.safety import step_is_safe


def free_problem(robot: PlanarChain, goal) -> Problem:
    """Attraction only, no obstacles, no self-collision."""
    return Problem(robot, World(robot, [], self_collision=False),
                   PositionAttraction(np.asarray(goal, dtype=float)), [], rho0=0.0)


# --------------------------------------------------------------------------------------
# Stagnation by the stall window.
# --------------------------------------------------------------------------------------

FAR_GOAL = np.array([3.0, 8.0])
"""8.5 m from the base of a 1 m arm: the best reachable error is 7.544 m."""


def far_run(method: str, window: int) -> PlanResult:
    """Paper step towards an unreachable goal: a fixed step never vanishes, so only the
    stall window can end the run before its iteration limit."""
    robot = PlanarChain(0.2, 5)
    settings = SolverSettings(method=method, step="paper", alpha=0.02, stall_window=window,
                              max_iterations=3000)
    # check_goal=False: the goal is out of reach on purpose, to exercise the stop rule.
    return solve(free_problem(robot, FAR_GOAL), robot.upright(), settings, check_goal=False)


def window_condition_holds(r: PlanResult, window: int, tol: float) -> bool:
    """Whether the lowest potential of the last ``window`` iterations improved on the
    lowest before them by less than ``tol`` relative: what the window rule tests."""
    u = r.potential
    before = float(u[: r.iterations - window + 1].min())
    return float(u.min()) > before - tol * max(abs(before), 1e-12)


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
def test_stall_window_ends_an_unreachable_run_and_a_longer_window_runs_longer(method):
    tol = SolverSettings().stall_tol
    runs = {w: far_run(method, w) for w in (40, 160)}
    for w, r in runs.items():
        assert r.reason == "stagnation", (w, r.reason)
        assert not r.converged
        assert w <= r.iterations < 3000
        assert window_condition_holds(r, w, tol)
        # It stalled at the best reachable point, stretched towards the goal.
        assert r.final_error == pytest.approx(np.linalg.norm(FAR_GOAL) - 1.0, abs=0.01)
    assert runs[160].iterations > runs[40].iterations


def test_stall_window_does_not_end_a_run_that_still_improves():
    # Gradient descent with a tiny fixed step creeps steadily towards a reachable goal:
    # every window lowers the potential, so a window must not stop it.
    robot = PlanarChain(0.2, 5)
    q0 = np.array([0.3, 0.4, 0.3, 0.2, 0.1])
    settings = SolverSettings(method="gd", step="paper", alpha=2e-3, stall_window=20,
                              max_iterations=300, tolerance=1e-3)
    r = solve(free_problem(robot, [0.2, 0.7]), q0, settings)
    assert r.reason == "max_iterations"
    assert r.iterations == 300
    assert np.all(np.diff(r.potential[:301:20]) < 0)


# --------------------------------------------------------------------------------------
# Blocked: every cut of a paper step exhausted.
# --------------------------------------------------------------------------------------


def pulled_into_obstacle() -> tuple[Problem, np.ndarray]:
    """A goal at a point obstacle's centre, and no repulsion: the attraction alone pulls
    the arm into the forbidden zone, which only the continuous check keeps it out of."""
    robot = PlanarChain(0.3, 3)
    centre = np.array([0.25, 0.65])
    world = World(robot, [Spheres(centre[None], np.array([0.0]))], self_collision=False)
    problem = Problem(robot, world, PositionAttraction(centre), [], rho0=0.05)
    return problem, robot.upright()


@pytest.mark.parametrize("method", ["newton", "gd"])
def test_paper_step_ends_blocked_when_every_cut_is_unsafe(method):
    problem, q0 = pulled_into_obstacle()
    alpha = 0.05
    settings = SolverSettings(method=method, step="paper", alpha=alpha, max_iterations=2000,
                              tolerance=1e-3)
    r = solve(problem, q0, settings, check_goal=False)  # the goal is inside rho0 on purpose
    assert r.reason == "blocked", r.reason
    assert not r.converged and r.iterations < 2000
    assert r.safety_cuts > 0
    assert np.all(r.clearance_links > 0)  # never inside the forbidden zone
    # It was stopped at the edge of the zone, not short of it.
    assert r.clearance_links[-1].min() < 1e-4
    if method == "gd":
        # The paper step from there, along -g, is unsafe at full length and when cut.
        ev = problem.evaluate(r.q[-1])
        g = problem.model(ev, hessian=False).g
        dq = -alpha * g / np.linalg.norm(g)
        for k in (0, 5, 20):
            assert not step_is_safe(problem, ev, dq * 0.5**k)[0], k


def test_safeguarded_step_ends_the_same_case_as_stagnation_not_blocked():
    problem, q0 = pulled_into_obstacle()
    r = solve(problem, q0, SolverSettings(max_iterations=2000, tolerance=1e-3), check_goal=False)
    assert r.reason == "stagnation"
    assert np.all(r.clearance_links > 0)


# --------------------------------------------------------------------------------------
# Settled: stop_at_goal = False, the step norm under settle_step past the tolerance.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("settle_step", [1e-4, 1e-6])
def test_run_past_the_goal_settles_when_the_step_vanishes(settle_step):
    robot = PlanarChain(0.2, 5)
    q0 = np.array([0.3, 0.4, 0.3, 0.2, 0.1])
    problem = free_problem(robot, [0.2, 0.7])
    tol = 0.01
    common = dict(tolerance=tol, max_iterations=500)
    at_goal = solve(problem, q0, SolverSettings(**common))
    r = solve(problem, q0, SolverSettings(stop_at_goal=False, settle_step=settle_step,
                                          **common))
    assert at_goal.reason == "goal"
    assert r.reason == "settled" and r.converged
    # Same path up to the goal, then on past it until the first step below settle_step.
    assert r.goal_iteration == at_goal.iterations
    np.testing.assert_allclose(r.q[: at_goal.iterations + 1], at_goal.q, atol=0)
    assert r.iterations > r.goal_iteration
    steps = np.linalg.norm(np.diff(r.q, axis=0), axis=1)
    assert steps[-1] < settle_step
    assert np.all(steps[r.goal_iteration : r.iterations - 1] >= settle_step)
    # Settled at the minimum: the goal itself, far inside the tolerance.
    assert r.final_error < 1e-3 * tol
    assert r.settle_iterations == r.iterations - r.goal_iteration


def test_settle_step_is_only_tested_after_the_goal_is_reached():
    # A huge settle_step must not end a run before it reaches the tolerance.
    robot = PlanarChain(0.2, 5)
    q0 = np.array([0.3, 0.4, 0.3, 0.2, 0.1])
    r = solve(free_problem(robot, [0.2, 0.7]), q0,
              SolverSettings(stop_at_goal=False, settle_step=10.0, tolerance=0.01))
    assert r.reason == "settled"
    assert r.goal_iteration >= 2
    assert r.goal_iteration <= r.iterations <= r.goal_iteration + 1
    assert np.linalg.norm(r.p_ee[r.goal_iteration - 1] - r.goal) >= 0.01


def test_a_larger_settle_step_settles_earlier():
    # Newton converges quadratically here: steps of 4e-5 then 4e-10 rad after the goal.
    robot = PlanarChain(0.2, 5)
    q0 = np.array([0.3, 0.4, 0.3, 0.2, 0.1])
    problem = free_problem(robot, [0.2, 0.7])
    its = [solve(problem, q0, SolverSettings(stop_at_goal=False, settle_step=s,
                                             tolerance=0.01)).iterations
           for s in (1e-4, 1e-6)]
    assert its[0] < its[1]
