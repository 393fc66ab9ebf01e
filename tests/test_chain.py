"""The generated spatial chain: its structure, and a plan among spheres."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from newtonapf.errors import InputError
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.chain import spatial_chain
from newtonapf.problem import Problem
from newtonapf.solver import solve


def test_chain_is_straight_along_x_with_alternating_axes():
    chain = spatial_chain(6, link_length=0.2, link_radius=0.03, base=(1.0, 2.0, 3.0))
    state = chain.state(np.zeros(6))
    x = 1.0 + 0.2 * np.arange(6)
    np.testing.assert_allclose(state.seg_a, np.c_[x, np.full(6, 2.0), np.full(6, 3.0)], atol=1e-12)
    np.testing.assert_allclose(state.seg_b[:, 0], x + 0.2, atol=1e-12)
    np.testing.assert_allclose(state.p_world_ee, [2.2, 2.0, 3.0], atol=1e-12)
    axes = state.ee_angular_jacobian().T
    np.testing.assert_allclose(axes[0::2], np.tile([0.0, 1.0, 0.0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(axes[1::2], np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-12)
    assert np.all(chain.radii == 0.03)
    # Neighbours share a joint; every other pair is checked.
    assert len(chain.self_pairs) == 6 * 5 // 2 - 5
    assert np.all(np.abs(chain.self_pairs[:, 0] - chain.self_pairs[:, 1]) >= 2)


def test_chain_bends_as_its_axes_say():
    chain = spatial_chain(2, link_length=1.0, link_radius=0.0)
    # Joint 1 about y by +90 degrees sends the chain (along x) to -z.
    np.testing.assert_allclose(chain.state([np.pi / 2, 0]).p_world_ee, [0, 0, -2], atol=1e-12)
    # Joint 2 about z by +90 degrees sends link 2 to +y.
    np.testing.assert_allclose(chain.state([0, np.pi / 2]).p_world_ee, [1, 1, 0], atol=1e-12)


def test_chain_base_rotation_and_limits():
    rot = pin.utils.rotate("y", -np.pi / 2)  # x onto +z: an upright chain
    chain = spatial_chain(3, link_length=0.5, R_world_base=rot, joint_limit=1.0, velocity_limit=2.0)
    np.testing.assert_allclose(chain.state(np.zeros(3)).p_world_ee, [0, 0, 1.5], atol=1e-12)
    np.testing.assert_array_equal(chain.lower, -np.ones(3))
    np.testing.assert_array_equal(chain.upper, np.ones(3))
    np.testing.assert_array_equal(chain.velocity_limit, np.full(3, 2.0))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"n_links": 1}, "robot.links"),
        ({"n_links": 4, "link_length": 0.0}, "robot.link_length"),
        ({"n_links": 4, "link_radius": 0.06}, "robot.link_radius"),
        ({"n_links": 4, "base": (0.0, 0.0)}, "robot.base"),
        ({"n_links": 4, "R_world_base": np.diag([1.0, 1.0, -1.0])}, "robot.R_world_base"),
        ({"n_links": 4, "joint_limit": -1.0}, "robot.joint_limit"),
    ],
)
def test_chain_rejects_bad_arguments(kwargs, field):
    with pytest.raises(InputError) as err:
        spatial_chain(**kwargs)
    assert err.value.field == field


def test_twenty_link_chain_reaches_goal_among_spheres():
    chain = spatial_chain(20, link_length=0.1, link_radius=0.02, joint_limit=2.0)
    q0 = np.zeros(20)
    goal = np.array([1.0, 0.9, 0.4])
    centers = np.array(
        [[1.2, 0.35, 0.1], [0.7, 0.6, 0.3], [1.4, 0.9, 0.5], [0.9, 0.3, -0.3], [0.4, 0.2, 0.25]]
    )
    spheres = Spheres(centers, np.array([0.1, 0.1, 0.1, 0.12, 0.08]))
    fields = [
        ObstacleRepulsion(Barrier(0.02, 0.1, 1e-3, name="obstacles")),
        SelfCollisionRepulsion(Barrier(0.0, 0.04, 1e-3, name="self_collision")),
        JointLimitRepulsion(Barrier(0.0, 0.2, 1e-3, name="joint_limits"), chain.lower, chain.upper),
    ]
    pb = Problem(chain, World(chain, [spheres]), PositionAttraction(goal), fields, rho0=0.02)
    res = solve(pb, q0)
    assert res.converged, (res.reason, res.final_error)
    assert res.clearance_links.min() > 0 and res.clearance_self.min() > 0
    assert res.joint_margin.min() >= 0
    # The spheres were in the way: the arm came within their influence distance.
    assert res.clearance_links.min() < 0.1 - 0.02
    for a, b in zip(res.q[:-1], res.q[1:], strict=True):
        for t in (0.25, 0.5, 0.75):
            assert pb.evaluate(a + t * (b - a)).clearance.safe
