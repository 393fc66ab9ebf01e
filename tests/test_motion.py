"""Obstacle motion: trajectories, and worlds updated in place between ticks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from newtonapf.control.motion import ConstantVelocity, PathMotion, WorldMotion
from newtonapf.errors import InputError
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain


def test_constant_velocity_is_linear_in_time():
    m = ConstantVelocity(np.array([1.0, 2.0]), np.array([0.5, -0.25]))
    np.testing.assert_allclose(m.position(0.0), [1.0, 2.0])
    np.testing.assert_allclose(m.position(4.0), [3.0, 1.0])
    np.testing.assert_allclose(m.velocity(7.0), [0.5, -0.25])


def test_path_interpolates_and_holds_the_last_waypoint():
    m = PathMotion([0.0, 1.0, 3.0], [[0, 0], [1, 0], [1, 4]])
    np.testing.assert_allclose(m.position(0.5), [0.5, 0.0])
    np.testing.assert_allclose(m.position(2.0), [1.0, 2.0])
    np.testing.assert_allclose(m.velocity(0.5), [1.0, 0.0])
    np.testing.assert_allclose(m.velocity(2.0), [0.0, 2.0])
    np.testing.assert_allclose(m.position(10.0), [1.0, 4.0])
    np.testing.assert_allclose(m.velocity(10.0), [0.0, 0.0])


def test_looping_path_repeats_with_the_last_time_as_period():
    m = PathMotion([0.0, 1.0, 2.0], [[0, 0], [2, 0], [0, 0]], loop=True)
    np.testing.assert_allclose(m.position(0.5), m.position(2.5))
    np.testing.assert_allclose(m.position(1.5), [1.0, 0.0])
    np.testing.assert_allclose(m.velocity(3.5), [-2.0, 0.0])


@pytest.mark.parametrize(
    ("times", "points", "loop", "words"),
    [
        ([0.5, 1.0], [[0, 0], [1, 1]], False, "must be 0"),
        ([0.0, 1.0, 1.0], [[0, 0], [1, 1], [2, 2]], False, "strictly increase"),
        ([0.0, 2.0, 1.0], [[0, 0], [1, 1], [2, 2]], False, "strictly increase"),
        ([0.0, 1.0], [[0, 0], [1, 1]], True, "must equal the first"),
        ([0.0, np.nan], [[0, 0], [1, 1]], False, "finite"),
    ],
)
def test_bad_paths_are_refused(times, points, loop, words):
    with pytest.raises(InputError, match=words):
        PathMotion(times, points, loop, key="obstacles[2].path")


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.01, 2.0), min_size=1, max_size=5), st.integers(0, 10_000))
def test_path_velocity_is_the_derivative_of_its_position(gaps, seed):
    rng = np.random.default_rng(seed)
    times = np.concatenate(([0.0], np.cumsum(gaps)))
    pts = rng.normal(size=(times.size, 3))
    m = PathMotion(times, pts)
    t = rng.uniform(0, times[-1])
    # Keep clear of the waypoints, where the velocity jumps.
    if np.min(np.abs(times - t)) < 1e-4:
        return
    h = 1e-6
    fd = (m.position(t + h) - m.position(t - h)) / (2 * h)
    np.testing.assert_allclose(m.velocity(t), fd, rtol=1e-6, atol=1e-6)


def _chain_world(centers):
    chain = PlanarChain(0.2, n_links=5)
    return chain, World(chain, [Spheres(np.asarray(centers, float), 0.05)], self_collision=False)


def test_world_update_equals_a_world_built_at_the_new_place():
    chain, moved = _chain_world([[0.3, 0.4], [1.0, 1.0]])
    _, fresh = _chain_world([[0.1, 0.6], [1.0, 1.0]])
    version = moved.version
    moved.update(np.array([[0.1, 0.6], [1.0, 1.0]]), np.array([[0.2, 0.0], [0.0, 0.0]]))
    assert moved.version == version + 1
    state = chain.state(np.full(5, 0.3))
    a = moved.proximity(state, 0.5, 0.0).obstacle_rho
    b = fresh.proximity(state, 0.5, 0.0).obstacle_rho
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(moved.obstacle_velocities, [[0.2, 0.0], [0.0, 0.0]])


def test_world_motion_moves_the_named_obstacles_only():
    chain, world = _chain_world([[0.3, 0.4], [1.0, 1.0]])
    motion = WorldMotion(world, {0: ConstantVelocity(np.array([0.3, 0.4]), np.array([0.0, -0.1]))})
    motion.apply(2.0)
    np.testing.assert_allclose(world.obstacle_positions(), [[0.3, 0.2], [1.0, 1.0]])
    np.testing.assert_allclose(world.obstacle_velocities, [[0.0, -0.1], [0.0, 0.0]])


def test_world_update_refuses_bad_shapes_and_values():
    _, world = _chain_world([[0.3, 0.4]])
    with pytest.raises(InputError, match="positions"):
        world.update(np.zeros((2, 2)))
    with pytest.raises(InputError, match="positions"):
        world.update(np.array([[np.nan, 0.0]]))
    with pytest.raises(InputError, match="velocities"):
        world.update(velocities=np.array([[np.inf, 0.0]]))
    with pytest.raises(InputError, match="no such obstacle"):
        WorldMotion(world, {3: ConstantVelocity(np.zeros(2), np.zeros(2))})


def test_spatial_groups_translate_rigidly():
    pytest.importorskip("coal")
    from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces
    from newtonapf.kinematics.chain import spatial_chain

    robot = spatial_chain(4, 0.25)
    boxes = Boxes(np.array([[0.3, 0.2, 0.5]]), np.array([[0.05, 0.1, 0.05]]))
    caps = Capsules(np.array([[0.2, -0.3, 0.1]]), np.array([[0.2, -0.3, 0.6]]), 0.04)
    floor = HalfSpaces(np.array([[0.0, 0.0, 1.0]]), np.array([-0.5]))
    world = World(robot, [boxes, caps, floor], self_collision=False)
    delta = np.array([0.05, -0.02, 0.1])
    p = world.obstacle_positions()
    assert np.isnan(p[2]).all()
    new = p.copy()
    new[:2] += delta
    world.update(new)
    fresh = World(robot, [
        Boxes(np.array([[0.3, 0.2, 0.5]]) + delta, np.array([[0.05, 0.1, 0.05]])),
        Capsules(np.array([[0.2, -0.3, 0.1]]) + delta, np.array([[0.2, -0.3, 0.6]]) + delta, 0.04),
        HalfSpaces(np.array([[0.0, 0.0, 1.0]]), np.array([-0.5])),
    ], self_collision=False)
    state = robot.state(np.array([0.3, -0.4, 0.5, 0.2]))
    np.testing.assert_allclose(
        world.proximity(state, 0.5, 0.0).obstacle_rho,
        fresh.proximity(state, 0.5, 0.0).obstacle_rho, atol=1e-9,
    )
    moved_floor = new.copy()
    moved_floor[2] = [0.0, 0.0, 1.0]
    with pytest.raises(InputError, match="half-space cannot move"):
        world.update(moved_floor)
