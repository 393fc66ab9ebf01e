"""The run loop's stopping rules and the hard joint-limit clamp."""

import numpy as np
import pytest

from newtonapf import Problem, SolverSettings, solve
from newtonapf.fields import PositionAttraction
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain


def _free_problem(robot, goal):
    return Problem(robot, World(robot, [], self_collision=False),
                   PositionAttraction(np.asarray(goal, dtype=float)), [], rho0=0.0)


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
def test_unreachable_planar_goal_ends_as_stagnation_at_full_stretch(method):
    robot = PlanarChain(0.2, 5)  # 1 m long; goal 10 m away: best possible error is 9 m
    problem = _free_problem(robot, [10.0, 0.0])
    settings = SolverSettings(method=method, max_iterations=5000)
    r = solve(problem, robot.upright(), settings, check_goal=False)  # out of reach on purpose
    assert r.reason == "stagnation"
    assert r.iterations < settings.max_iterations
    assert r.final_error == pytest.approx(9.0, abs=2e-3)


def test_unreachable_spatial_goal_ends_as_stagnation():
    robots = pytest.importorskip("newtonapf.robots")
    robot = robots.load_robot("iiwa14")
    problem = Problem(robot, World(robot, []), PositionAttraction(np.array([3.0, 0.0, 0.5])),
                      [], rho0=0.0)
    settings = SolverSettings(max_iterations=3000)
    r = solve(problem, np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]), settings,
              check_goal=False)  # out of reach on purpose
    assert r.reason == "stagnation"
    assert r.iterations < settings.max_iterations
    # Stretched, the flange is 0.42 + 0.40 + 0.126 = 0.946 m from the shoulder joint at
    # (0, 0, 0.36); the goal is 2.6 m away. The run must end stretched towards it.
    shoulder = np.array([0.0, 0.0, 0.36])
    reach = np.linalg.norm(r.p_ee[-1] - shoulder)
    assert reach > 0.94
    assert np.all(r.q >= robot.lower - 1e-12) and np.all(r.q <= robot.upper + 1e-12)


@pytest.mark.parametrize("step", ["safeguarded", "paper"])
def test_hard_clamp_keeps_every_iterate_inside_limits_without_a_limit_field(step):
    # Reaching (0, 1) from (1, 0) needs joint 1 at +pi/2 but it is limited to 0.5 rad:
    # with no joint-limit repulsion only the clamp (and the check) keep it inside.
    lim = 0.5
    robot = PlanarChain(0.5, 2, lower=[-lim, -2.5], upper=[lim, 2.5])
    problem = _free_problem(robot, [0.0, 1.0])
    r = solve(problem, np.zeros(2), SolverSettings(step=step, alpha=0.05, max_iterations=400))
    assert np.all(r.q[:, 0] <= lim) and np.all(r.q[:, 0] >= -lim)
    # It presses against the limit rather than stopping short of it.
    assert r.q[:, 0].max() == pytest.approx(lim, abs=1e-9)
