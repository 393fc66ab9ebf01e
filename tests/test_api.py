"""The Python API's papercuts: one rho0, public home poses, the joint-limit warning, and
solve refusing a goal that cannot be reached, as the scene loader does."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from newtonapf import Problem, SolverSettings, UnreachableGoalError, solve
from newtonapf.errors import CollisionAtStartError, InputError, JointLimitWarning
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import scene_from_dict

OBSTACLE = ObstacleRepulsion(Barrier(0.03, 0.13, 2.5e-3))
SELF = SelfCollisionRepulsion(Barrier(0.01, 0.05, 4e-4))


def _planar(**kw):
    robot = PlanarChain(0.2, 5, **kw)
    world = World(robot, [Spheres(np.array([[0.3, 0.6]]), 0.05)])
    return robot, world, PositionAttraction(np.array([0.4, 0.6]))


# ---------------------------------------------------------------- rho0, once


def test_problem_takes_rho0_and_self_rho0_from_the_barriers():
    robot, world, goal = _planar()
    p = Problem(robot, world, goal, [OBSTACLE, SELF])
    assert (p.rho0, p.self_rho0) == (0.03, 0.01)
    # The start check uses them: a link 0.02 m from the sphere is inside rho0 = 0.03.
    q = np.array([np.pi / 2, 0, 0, 0, 0])
    near = World(robot, [Spheres(np.array([[0.02 + 0.0, 0.3]]), 0.0)])
    with pytest.raises(CollisionAtStartError, match="inside rho0 = 0.03 m"):
        Problem(robot, near, goal, [OBSTACLE, SELF]).check_start(q)


def test_problem_without_fields_has_rho0_zero():
    robot, world, goal = _planar()
    p = Problem(robot, world, goal, [])
    assert (p.rho0, p.self_rho0) == (0.0, 0.0)


def test_every_existing_call_still_works():
    robot, world, goal = _planar()
    for p in (Problem(robot, world, goal, [OBSTACLE, SELF], 0.03, 0.01),
              Problem(robot, world, goal, [OBSTACLE, SELF], rho0=0.03, self_rho0=0.01),
              Problem(robot, world, goal, [OBSTACLE], rho0=0.03),
              Problem(robot, world, goal, [], rho0=0.05)):
        assert p.rho0 in (0.03, 0.05)
    assert Problem(robot, world, goal, [], rho0=0.05).rho0 == 0.05


def test_a_rho0_that_disagrees_with_the_barrier_is_one_line():
    robot, world, goal = _planar()
    with pytest.raises(InputError) as info:
        Problem(robot, world, goal, [OBSTACLE, SELF], rho0=0.05)
    assert info.value.field == "Problem.rho0"
    assert str(info.value) == ("Problem.rho0: is 0.05 m, but the obstacle field's barrier has "
                               "rho0 = 0.03 m; leave rho0 out to take the barrier's")
    with pytest.raises(InputError, match="^Problem.self_rho0: is 0 m"):
        Problem(robot, world, goal, [OBSTACLE, SELF], self_rho0=0.0)


def test_two_obstacle_fields_with_different_rho0_need_one():
    robot, world, goal = _planar()
    other = ObstacleRepulsion(Barrier(0.02, 0.13, 2.5e-3))
    with pytest.raises(InputError, match="ObstacleRepulsion fields disagree, with rho0 = "
                                         "0.02, 0.03 m"):
        Problem(robot, world, goal, [OBSTACLE, other])


# ---------------------------------------------------------------- home poses


def test_home_poses_are_public_and_are_the_scenes():
    robots = pytest.importorskip("newtonapf.robots")
    for name in robots.SHIPPED:
        q = robots.home(name)
        scene = scene_from_dict({"robot": {"type": "urdf", "model": name, "q0": "home"},
                                 "goal": {"position": [0.4, 0.0, 0.6]}})
        np.testing.assert_array_equal(scene.q0, q)
        robot = robots.load_robot(name)
        assert q.shape == (robot.nq,)
        assert np.all(q > robot.lower) and np.all(q < robot.upper)
        q[0] = 1.0  # a new array each time
        assert robots.home(name)[0] == 0.0
    with pytest.raises(InputError, match="unknown 'ur5'; valid choices: iiwa14, panda"):
        robots.home("ur5")


# ---------------------------------------------------------------- joint limits


def _limited():
    return _planar(lower=np.full(5, -2.0), upper=np.full(5, 2.0))


def test_a_limited_robot_without_a_joint_limit_field_is_warned_about():
    robot, world, goal = _limited()
    with pytest.warns(JointLimitWarning, match="no JointLimitRepulsion"):
        Problem(robot, world, goal, [OBSTACLE, SELF])


def test_no_warning_with_the_field_or_without_limits():
    robot, world, goal = _limited()
    limits = JointLimitRepulsion(Barrier(0.0, 0.15, 5e-3), robot.lower, robot.upper)
    with warnings.catch_warnings():
        warnings.simplefilter("error", JointLimitWarning)
        Problem(robot, world, goal, [OBSTACLE, SELF, limits])
        Problem(*_planar(), [OBSTACLE, SELF])
        table = {"robot": {"type": "planar", "links": 3, "link_length": 0.3, "lower": -3.0,
                           "upper": 3.0}, "goal": {"position": [0.3, 0.5]}}
        scene_from_dict(table)  # the scene adds the field
        # ... or was told not to: no warning either.
        scene = scene_from_dict({**table, "field": {"joint_limits": {"enabled": False}}})
        assert not any(isinstance(f, JointLimitRepulsion) for f in scene.problem.fields)


# ---------------------------------------------------------------- solve's goal check


@pytest.mark.parametrize("goal", [[0.3, 0.6], [0.3, 0.64], [3.0, 0.0]],
                         ids=["centre", "inside-rho0", "beyond-reach"])
def test_solve_refuses_an_unreachable_goal_as_the_scene_loader_does(goal):
    table = {"robot": {"type": "planar", "links": 5, "link_length": 0.2},
             "goal": {"position": goal, "tolerance": 0.01},
             "obstacles": [{"center": [0.3, 0.6], "radius": 0.05}],
             "field": {"rho0": 0.03, "rho1": 0.13}}
    with pytest.raises(UnreachableGoalError) as from_scene:
        scene_from_dict(table)
    robot, world, _ = _planar()
    problem = Problem(robot, world, PositionAttraction(np.array(goal)), [OBSTACLE, SELF])
    # Refused before anything is solved: even before the start, here in collision, is.
    with pytest.raises(UnreachableGoalError) as from_solve:
        solve(problem, np.array([0.0, 0.0, 0.0, 0.0, 0.0]) + 3.0, SolverSettings())
    assert str(from_solve.value) == str(from_scene.value)
    assert from_solve.value.field == "goal.position"


def test_solve_can_be_told_to_go_as_near_as_it_can():
    robot, world, _ = _planar()
    problem = Problem(robot, world, PositionAttraction(np.array([0.3, 0.6])), [OBSTACLE, SELF])
    r = solve(problem, robot.upright(), SolverSettings(max_iterations=300), check_goal=False)
    assert not r.converged and r.reason in ("stagnation", "max_iterations")
    assert np.all(r.clearance_links > 0)


def test_a_reachable_goal_is_solved():
    robot, world, _ = _planar()
    problem = Problem(robot, world, PositionAttraction(np.array([-0.4, 0.6])), [OBSTACLE, SELF])
    assert solve(problem, robot.upright(), SolverSettings(tolerance=0.02)).converged
