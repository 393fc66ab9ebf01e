"""The matplotlib figures draw what geometry/shapes.py describes, and nothing of their own.

Each test gives an object shapes that differ from its own arrays (the obstacle group's
``shapes()``, the robot's ``link_shapes()``), and checks that the figure shows the shapes:
a figure that read the arrays, or switched on the group's type, would show the arrays.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from newtonapf import plotting
from newtonapf.fields import Barrier, JointLimitRepulsion, ObstacleRepulsion, PositionAttraction
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.geometry.shapes import Box, Capsule, Sphere
from newtonapf.kinematics import PlanarChain
from newtonapf.problem import Problem
from newtonapf.reproduce import figures
from newtonapf.solver import SolverSettings, solve


def _planar():
    robot = PlanarChain(0.2, 5)
    group = Spheres(np.array([[0.3, 0.6], [-0.3, 0.5]]), np.array([0.05, 0.0]))
    problem = Problem(robot, World(robot, [group]), PositionAttraction(np.array([-0.4, 0.6])),
                      [ObstacleRepulsion(Barrier(0.03, 0.13, 2.5e-3))])
    return robot, group, problem


def test_the_planar_figures_draw_the_obstacles_shapes(monkeypatch):
    robot, group, problem = _planar()
    shown = [Sphere([0.5, 0.9], 0.07), Sphere([-0.6, 0.2], 0.0)]
    monkeypatch.setattr(group, "shapes", lambda: shown)
    scene = figures.SceneGeometry.from_problem(problem)
    np.testing.assert_allclose(scene.centers, [[0.5, 0.9], [-0.6, 0.2]])
    fig = Figure()
    ax = fig.add_subplot()
    figures.draw_scene(ax, robot, robot.upright(), scene.obstacles, scene.goal,
                       rho0=scene.rho0, rho1=scene.rho1)
    discs = sorted((tuple(np.round(p.center, 9)), round(p.radius, 9)) for p in ax.patches)
    # Each obstacle: its forbidden disc (radius + rho0), its influence circle (+ rho1), and
    # the solid itself when it has a radius; plus the goal circle.
    expected = sorted([((0.5, 0.9), 0.1), ((0.5, 0.9), 0.2), ((0.5, 0.9), 0.07),
                       ((-0.6, 0.2), 0.03), ((-0.6, 0.2), 0.13),
                       ((-0.4, 0.6), scene.tolerance)])
    assert discs == expected


def test_the_planar_arm_is_drawn_from_its_link_shapes(monkeypatch):
    robot, _, problem = _planar()
    q = robot.upright()
    own = robot.link_shapes(robot.state(q))
    moved = [Capsule(c.a + [0.1, 0.0], c.b + [0.1, 0.0], c.radius) for c in own]
    monkeypatch.setattr(robot, "link_shapes", lambda _state: moved)
    fig = Figure()
    ax = fig.add_subplot()
    scene = figures.SceneGeometry.from_problem(problem)
    (arm,) = figures.draw_scene(ax, robot, q, scene.obstacles, scene.goal, rho0=scene.rho0)
    np.testing.assert_allclose(np.column_stack(arm.get_data()),
                               [*(c.a for c in moved), moved[-1].b])


def test_a_planar_figure_refuses_a_shape_it_cannot_draw(monkeypatch):
    _, group, problem = _planar()
    monkeypatch.setattr(group, "shapes", lambda: [Capsule([0, 0, 0], [0, 0, 1], 0.1)])
    with pytest.raises(Exception, match="figure.obstacles: planar figures draw discs only, "
                                        "got a Capsule"):
        figures.SceneGeometry.from_problem(problem)


@pytest.fixture(scope="module")
def iiwa():
    robots = pytest.importorskip("newtonapf.robots")
    robot = robots.load_robot("iiwa14")
    group = Spheres(np.array([[0.55, -0.05, 0.75]]), np.array([0.08]))
    fields = [ObstacleRepulsion(Barrier(0.03, 0.13, 2.5e-3)),
              JointLimitRepulsion(Barrier(0.0, 0.15, 5e-3), robot.lower, robot.upper)]
    problem = Problem(robot, World(robot, [group]), PositionAttraction(np.array([0.5, 0.2, 0.5])),
                      fields)
    result = solve(problem, robots.home("iiwa14"), SolverSettings(max_iterations=5))
    return robot, group, problem, result


def test_the_spatial_figure_draws_the_obstacles_shapes(iiwa, monkeypatch):
    _, group, problem, result = iiwa
    monkeypatch.setattr(group, "shapes", lambda: [Box([0.4, 0.4, 0.3], [0.1, 0.1, 0.1],
                                                      np.eye(3))])
    fig = plotting.configurations_figure(problem, result, "shapes")
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert "Box" in labels and "Sphere" not in labels


def test_a_group_without_shapes_is_noted_not_drawn(iiwa, monkeypatch):
    _, group, problem, result = iiwa

    def none():
        raise NotImplementedError

    monkeypatch.setattr(group, "shapes", none)
    fig = plotting.configurations_figure(problem, result, "shapes")
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert "1 Spheres not drawn" in labels


def test_the_spatial_arm_is_drawn_from_its_link_shapes(iiwa, monkeypatch):
    robot, _, problem, result = iiwa
    moved = [Capsule(c.a + [0.0, 0.0, 0.2], c.b + [0.0, 0.0, 0.2], c.radius)
             for c in robot.link_shapes(robot.state(result.q[-1]))]
    monkeypatch.setattr(robot, "link_shapes", lambda _state: moved)
    fig = plotting.configurations_figure(problem, result, "links")
    ax = fig.axes[0]
    segments = [seg for coll in ax.collections if isinstance(coll, Line3DCollection)
                for seg in coll._segments3d]
    want = np.array([(c.a, c.b) for c in moved])
    assert segments and all(np.allclose(s, w) for s, w in zip(
        segments[-len(moved):], want, strict=True))
