"""OrientationAttraction: the error, its gradient and Hessians against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from newtonapf.errors import InputError
from newtonapf.fields import Barrier, JointLimitRepulsion, ObstacleRepulsion, PositionAttraction
from newtonapf.fields.orientation import OrientationAttraction, log3, quaternion_to_matrix
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.chain import spatial_chain
from newtonapf.problem import Problem
from newtonapf.robots import load_robot

H = 1e-6


@pytest.fixture(scope="module")
def robots():
    return [load_robot("iiwa14"), load_robot("panda"), spatial_chain(12, joint_limit=2.0)]


def fd_columns(f, q, h=H):
    return np.stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(q.size)], axis=-1)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
def test_quaternion_matches_pinocchio(wxyz):
    q = np.array(wxyz)
    if np.linalg.norm(q) < 1e-3:
        return
    ref = pin.Quaternion(*(q / np.linalg.norm(q))).toRotationMatrix()  # (w, x, y, z)
    np.testing.assert_allclose(quaternion_to_matrix(q), ref, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.floats(0.0, np.pi))
def test_log3_inverts_exp3(axis, angle):
    a = np.array(axis)
    if np.linalg.norm(a) < 1e-3:
        return
    v = angle * a / np.linalg.norm(a)
    e = log3(pin.exp3(v))
    if angle < np.pi - 1e-6:
        np.testing.assert_allclose(e, v, atol=1e-9)
    else:  # at pi, v and -v are the same rotation
        assert min(np.linalg.norm(e - v), np.linalg.norm(e + v)) < 1e-6


def test_value_is_half_gain_angle_squared(robots):
    robot = robots[0]
    rng = np.random.default_rng(0)
    state = robot.state(robot.random_configuration(rng))
    turn = pin.exp3(np.array([0.0, 0.3, 0.4]))  # 0.5 rad
    goal = turn.T @ state.R_world_ee  # R_ee R_goal^T = turn
    field = OrientationAttraction(goal, k_ori=3.0)
    np.testing.assert_allclose(field.error(state), [0.0, 0.3, 0.4], atol=1e-12)
    assert abs(field.value(state, None) - 0.5 * 3.0 * 0.25) < 1e-12
    assert abs(field.angle(state) - 0.5) < 1e-12
    q_wxyz = pin.Quaternion(goal).coeffs()[[3, 0, 1, 2]]  # pinocchio stores xyzw
    np.testing.assert_allclose(OrientationAttraction(q_wxyz).R_world_goal, goal, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_gradient_matches_fd_of_value(robots, seed):
    rng = np.random.default_rng(seed)
    for robot in robots:
        q = robot.random_configuration(rng)
        field = OrientationAttraction(rng.normal(size=4), k_ori=2.0)
        t = field.terms(robot.state(q), None)
        g = np.einsum("mkn,mk->n", t.jac, t.grad)
        fd = fd_columns(lambda x, f=field, r=robot: np.array(f.value(r.state(x), None)), q)
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)
        # Gauss-Newton: k I in the tangent space, so J^T H J is positive semi-definite.
        np.testing.assert_allclose(t.hess[0], 2.0 * np.eye(3))
        assert t.curvature is None


@pytest.mark.parametrize("seed", range(3))
def test_full_hessian_is_exact(robots, seed):
    rng = np.random.default_rng(10 + seed)
    for robot in robots:
        q = robot.random_configuration(rng)
        field = OrientationAttraction(rng.normal(size=4), k_ori=1.5)
        t = field.terms(robot.state(q), None, full=True)
        jw = t.jac[0]
        hess = jw.T @ t.hess[0] @ jw + t.curvature
        np.testing.assert_allclose(t.hess[0], t.hess[0].T, atol=1e-14)
        np.testing.assert_allclose(t.curvature, t.curvature.T, atol=1e-14)

        def grad(x, field=field, robot=robot):
            tt = field.terms(robot.state(x), None)
            return np.einsum("mkn,mk->n", tt.jac, tt.grad)

        fd = fd_columns(grad, q)
        np.testing.assert_allclose(hess, fd, rtol=1e-6, atol=1e-7)


def test_full_hessian_near_the_goal_and_the_gauss_newton_limit(robots):
    """At the goal both Hessians are k J^T J (the curvature term vanishes with e)."""
    robot = robots[0]
    q = np.full(7, 0.3)
    state = robot.state(q)
    field = OrientationAttraction(state.R_world_ee, k_ori=2.0)
    full = field.terms(state, None, full=True)
    gn = field.terms(state, None)
    np.testing.assert_allclose(full.hess, gn.hess, atol=1e-12)
    np.testing.assert_allclose(full.curvature, 0.0, atol=1e-12)
    assert field.value(state, None) < 1e-24


def test_orientation_goal_field_through_problem(robots):
    robot = robots[0]
    rng = np.random.default_rng(4)
    q = robot.random_configuration(rng, margin=0.3)
    state = robot.state(q)
    ori = OrientationAttraction(rng.normal(size=4), k_ori=0.5)
    fields = [
        ObstacleRepulsion(Barrier(0.02, 0.3, 1e-3)),
        JointLimitRepulsion(Barrier(0.0, 0.5, 1e-3, name="joint_limits"), robot.lower, robot.upper),
    ]
    spheres = Spheres(state.p_world_ee[None] + [[0.0, 0.0, 0.25]], [0.05])
    for full in (False, True):
        pb = Problem(
            robot,
            World(robot, [spheres], self_collision=False),
            PositionAttraction(state.p_world_ee + 0.1),
            fields,
            rho0=0.02,
            full_hessian=full,
            goal_fields=(ori,),
        )
        ev = pb.evaluate(q)
        assert ev.clearance.safe and len(ev.prox.obstacle) > 0
        model = pb.model(ev)
        fd = fd_columns(lambda x, pb=pb: np.array(pb.evaluate(x).value), q)
        np.testing.assert_allclose(model.g, fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    "goal, match",
    [
        (np.zeros(4), "zero norm"),
        (np.array([1.0, np.nan, 0.0, 0.0]), "finite"),
        (np.diag([1.0, 1.0, -1.0]), "rotation matrix"),
        (np.ones(3), "quaternion"),
    ],
)
def test_bad_goal_orientation(goal, match):
    with pytest.raises(InputError, match=match) as err:
        OrientationAttraction(goal)
    assert err.value.field == "goal.orientation"


def test_bad_gain():
    with pytest.raises(InputError, match="field.k_ori"):
        OrientationAttraction([1.0, 0.0, 0.0, 0.0], k_ori=0.0)
