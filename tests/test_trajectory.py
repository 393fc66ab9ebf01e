"""Time-parameterised plans: limits by finite differences, time-optimality, the continuous check.

Every check reads the samples themselves: velocities and accelerations are finite
differences computed here, each segment between samples goes through the planner's
own ``step_is_safe`` one by one, and distances to the verified path are brute force.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from newtonapf.errors import InputError
from newtonapf.kinematics import PlanarChain
from newtonapf.robots import load_robot
from newtonapf.scene import load_scene
from newtonapf.solver import solve
from newtonapf.solver.safety import step_is_safe
from newtonapf.trajectory import (
    PATH_TOLERANCE,
    JointLimits,
    default_limits,
    resolve_limits,
    scene_trajectory,
    time_parameterize,
)
from newtonapf.trajectory.path import BlendedPath, blended_path
from newtonapf.trajectory.timing import timed
from newtonapf.trajectory.verify import first_unsafe_segment
from test_trajectory_path import polyline_distance

SCENES = Path(__file__).resolve().parents[1] / "src" / "newtonapf" / "scenes"

SLACK = 1.01
"""Finite differences may exceed a limit by 1 % (rounding of the written numbers)."""


def finite_differences(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities on each interval and accelerations at each interior sample."""
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    a = np.diff(v, axis=0) / (0.5 * (t[2:] - t[:-2]))[:, None]
    return v, a


def assert_within_limits(t, q, qd, qdd, limits: JointLimits) -> None:
    v, a = finite_differences(t, q)
    assert np.all(np.abs(v) <= SLACK * limits.velocity), np.abs(v / limits.velocity).max()
    assert np.all(np.abs(a) <= SLACK * limits.acceleration), np.abs(a / limits.acceleration).max()
    assert np.all(np.abs(qd) <= SLACK * limits.velocity)
    assert np.all(np.abs(qdd) <= SLACK * limits.acceleration)


def assert_time_optimal(qd: np.ndarray, qdd: np.ndarray, limits: JointLimits) -> None:
    """At nearly every sample some joint is at its velocity or acceleration limit.

    A time-optimal law is bang-bang: at each point of the path it either accelerates or
    brakes as hard as some joint allows, or moves as fast as some joint allows. A law
    slowed anywhere leaves every joint short of its limits there.
    """
    active = np.maximum(np.abs(qd) / limits.velocity, np.abs(qdd) / limits.acceleration)
    assert np.mean(active.max(axis=1) > 0.95) > 0.9


def assert_every_segment_safe(problem, q: np.ndarray) -> None:
    ev = problem.evaluate(q[0])
    assert ev.clearance.safe
    for k in range(q.shape[0] - 1):
        ok, ev, _ = step_is_safe(problem, ev, q[k + 1] - q[k])
        assert ok, f"segment {k} of {q.shape[0] - 1} is not proven clear"


@pytest.fixture(scope="module")
def test2():
    scene = load_scene(SCENES / "paper_test2.toml")
    result = solve(scene.problem, scene.q0, scene.settings)
    assert result.converged
    return scene, result


# --------------------------------------------------------------------------------------
# The time law alone.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("length", "direction"), [
    (2.0, [1.0, 0.0, 0.0]),      # reaches full speed: trapezoid
    (0.05, [1.0, 0.0, 0.0]),     # too short for it: triangle
    (1.5, [0.6, -0.8, 0.0]),     # two joints, the one with the tighter limit rules
    (0.8, [0.2, 0.5, -0.84]),
])
def test_a_straight_path_takes_the_analytic_minimum_time(length, direction) -> None:
    u = np.asarray(direction) / np.linalg.norm(direction)
    limits = JointLimits(np.array([1.0, 2.0, 0.5]), np.array([10.0, 4.0, 7.0]),
                         np.full(3, 1e3))
    path = BlendedPath(np.array([np.zeros(3), length * u]), 1e-3)
    dt = 1e-3
    s = timed(path, limits, dt)
    moving = np.abs(u) > 0
    vmax = float(np.min(limits.velocity[moving] / np.abs(u[moving])))
    amax = float(np.min(limits.acceleration[moving] / np.abs(u[moving])))
    if length >= vmax**2 / amax:
        best = length / vmax + vmax / amax
    else:
        best = 2.0 * math.sqrt(length / amax)
    # toppra's grid gives up a little; the duration is rounded up to whole periods.
    assert best <= s.duration <= 1.01 * best + dt
    assert_within_limits(s.t, s.q, s.qd, s.qdd, limits)
    np.testing.assert_array_equal(s.q[0], np.zeros(3))
    np.testing.assert_array_equal(s.q[-1], length * u)
    assert np.all(s.qd[0] == 0) and np.all(s.qd[-1] == 0)


def test_the_written_derivatives_are_those_of_the_positions() -> None:
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(size=(6, 4)) * 0.4, axis=0)
    limits = JointLimits(np.full(4, 1.5), np.full(4, 8.0), np.full(4, 1e3))
    s = timed(blended_path(q, 1e-2), limits, 1e-3)
    v, a = finite_differences(s.t, s.q)
    # Central differences against the written qd and qdd, away from the blends' kinks.
    mid_v = 0.5 * (v[1:] + v[:-1])
    assert np.median(np.abs(mid_v - s.qd[1:-1])) < 1e-4
    assert np.quantile(np.abs(a - s.qdd[1:-1]), 0.9) < 1e-2 * limits.acceleration[0]


# --------------------------------------------------------------------------------------
# A real plan: limits, time-optimality, the path, the continuous check.
# --------------------------------------------------------------------------------------


def test_a_plan_keeps_the_limits_and_reaches_them(test2) -> None:
    scene, result = test2
    limits = resolve_limits(scene.problem.robot)
    traj = time_parameterize(scene.problem, result.q, limits, 1e-3)
    assert_within_limits(traj.t, traj.q, traj.qd, traj.qdd, limits)
    assert_time_optimal(traj.qd, traj.qdd, limits)
    # Some joint moves at its speed limit, and one accelerates at its limit.
    v, a = finite_differences(traj.t, traj.q)
    assert np.abs(v / limits.velocity).max() > 0.97
    assert np.abs(a / limits.acceleration).max() > 0.97
    np.testing.assert_array_equal(traj.q[0], result.q[0])
    np.testing.assert_array_equal(traj.q[-1], result.q[-1])
    np.testing.assert_allclose(np.diff(traj.t), 1e-3, rtol=1e-9)


def test_a_plan_stays_within_the_tolerance_of_the_verified_path(test2) -> None:
    scene, result = test2
    traj = scene_trajectory(scene, result.q)
    d = polyline_distance(traj.q, result.q)
    assert d.max() <= PATH_TOLERANCE + 1e-12
    assert traj.deviation == pytest.approx(d.max(), rel=1e-9)
    assert traj.tolerance == PATH_TOLERANCE


def test_every_segment_between_samples_is_proven_clear(test2) -> None:
    scene, result = test2
    traj = scene_trajectory(scene, result.q)
    assert_every_segment_safe(scene.problem, traj.q)


def test_corners_that_cut_into_an_obstacle_are_rounded_less(test2) -> None:
    scene, result = test2
    limits = resolve_limits(scene.problem.robot)
    # Rounded within 1 rad, the path cuts through an obstacle (step_is_safe, one
    # segment at a time, says so); the trajectory returned is rounded less, and clear.
    wide = timed(blended_path(result.q, 1.0), limits, 0.01)
    ev, crossed = scene.problem.evaluate(wide.q[0]), False
    for k in range(wide.q.shape[0] - 1):
        ok, end, _ = step_is_safe(scene.problem, ev, wide.q[k + 1] - wide.q[k])
        if not ok:
            crossed = True
            break
        ev = end
    assert crossed
    traj = time_parameterize(scene.problem, result.q, limits, 0.01, tolerance=1.0)
    assert traj.tolerance < 1.0
    assert polyline_distance(traj.q, result.q).max() <= traj.tolerance + 1e-12
    assert_every_segment_safe(scene.problem, traj.q)


def test_the_segment_check_finds_a_segment_through_an_obstacle() -> None:
    from newtonapf.fields import Barrier, ObstacleRepulsion, PositionAttraction
    from newtonapf.geometry.obstacles import Spheres
    from newtonapf.geometry.proximity import World
    from newtonapf.problem import Problem

    robot = PlanarChain(1.0, n_links=2)
    # A point obstacle on the unit circle at 90 deg: link 1 sweeps through it from
    # 60 to 120 deg, though both ends are clear.
    world = World(robot, [Spheres(np.array([[0.0, 0.5]]), np.array([0.0]))],
                  self_collision=False)
    problem = Problem(robot, world, PositionAttraction(np.array([1.0, 1.0])),
                      [ObstacleRepulsion(Barrier(0.01, 0.05, 1.0))], rho0=0.01)
    samples = np.array([[np.pi / 3, 0.0], [np.pi / 3 + 0.01, 0.0], [2 * np.pi / 3, 0.0],
                        [2 * np.pi / 3 + 0.01, 0.0]])
    assert first_unsafe_segment(problem, samples) == 1
    assert first_unsafe_segment(problem, samples[:2]) is None
    assert first_unsafe_segment(problem, samples[2:]) is None
    inside = np.array([[np.pi / 2, 0.0], [np.pi / 2 + 0.1, 0.0]])
    assert first_unsafe_segment(problem, inside) == -1


def test_no_motion_is_one_sample_at_rest(test2) -> None:
    scene, _ = test2
    q = np.tile(scene.q0, (3, 1))
    traj = time_parameterize(scene.problem, q, resolve_limits(scene.problem.robot), 1e-3)
    assert traj.t.tolist() == [0.0] and traj.duration == 0.0
    np.testing.assert_array_equal(traj.q[0], scene.q0)
    assert np.all(traj.qd == 0) and np.all(traj.qdd == 0)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"dt": 0.0}, "dt"), ({"dt": math.nan}, "dt"), ({"tolerance": -1e-3}, "tolerance"),
    ({"tolerance": 0.0}, "tolerance"),
])
def test_bad_arguments_name_the_argument(test2, kwargs, field) -> None:
    scene, result = test2
    args = {"dt": 1e-3, "tolerance": 1e-3, **kwargs}
    with pytest.raises(InputError) as e:
        time_parameterize(scene.problem, result.q, resolve_limits(scene.problem.robot), **args)
    assert e.value.field == field


# --------------------------------------------------------------------------------------
# Limits.
# --------------------------------------------------------------------------------------


def test_the_panda_keeps_its_urdf_speeds_and_datasheet_accelerations() -> None:
    lim = default_limits(load_robot("panda"))
    np.testing.assert_allclose(lim.velocity, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(lim.acceleration, [15, 7.5, 10, 12.5, 15, 20, 20])
    iiwa = default_limits(load_robot("iiwa14"))
    np.testing.assert_allclose(iiwa.velocity, np.radians([85, 85, 100, 75, 130, 135, 135]),
                               rtol=1e-3)
    np.testing.assert_allclose(iiwa.acceleration, 10.0)
    planar = default_limits(PlanarChain(0.2, n_links=4))
    np.testing.assert_allclose(planar.velocity, 1.0)
    np.testing.assert_allclose(planar.acceleration, 10.0)


def test_the_scene_limits_replace_the_robot_ones() -> None:
    robot = load_robot("panda")
    lim = resolve_limits(robot, velocity=0.5, acceleration=[1, 2, 3, 4, 5, 6, 7])
    np.testing.assert_allclose(lim.velocity, 0.5)
    np.testing.assert_allclose(lim.acceleration, [1, 2, 3, 4, 5, 6, 7])
    with pytest.raises(InputError) as e:
        resolve_limits(robot, acceleration=[1, 2])
    assert e.value.field == "control.max_joint_acceleration"
    with pytest.raises(InputError, match="control.max_joint_velocity"):
        resolve_limits(robot, velocity=-1.0)
