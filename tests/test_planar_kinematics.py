"""Planar chain kinematics against an independent closed form and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import assert_close, central_fd, fk_joints, fk_path, fk_points
from newtonapf.errors import InputError
from newtonapf.kinematics import PlanarChain

SIZES = (2, 3, 15, 60)


def random_chain(rng: np.random.Generator, n: int) -> PlanarChain:
    return PlanarChain(rng.uniform(0.05, 0.5, n), base=rng.uniform(-1, 1, 2))


def random_points(rng: np.random.Generator, n: int, m: int = 7):
    links = rng.integers(0, n, m)
    links[0], links[-1] = 0, n - 1  # always exercise the first and the last link
    t = rng.uniform(0, 1, m)
    t[1] = 0.0
    t[2 % m] = 1.0
    return links, t


@pytest.mark.parametrize("n", SIZES)
def test_forward_kinematics_matches_closed_form(n, rng):
    chain = random_chain(rng, n)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, n)
        state = chain.state(q)
        expected = fk_joints(chain.link_lengths, chain.base, q)
        np.testing.assert_allclose(state.p_world_joints, expected, atol=1e-12)
        np.testing.assert_allclose(state.seg_a, expected[:-1], atol=1e-12)
        np.testing.assert_allclose(state.seg_b, expected[1:], atol=1e-12)
        np.testing.assert_allclose(state.p_world_ee, expected[-1], atol=1e-12)


@pytest.mark.parametrize("n", SIZES)
def test_upright_tip_is_straight_above_base(n):
    base = np.array([0.3, -0.7])
    chain = PlanarChain(0.25, n_links=n, base=base)
    state = chain.state(chain.upright())
    np.testing.assert_allclose(state.p_world_ee, base + [0.0, n * 0.25], atol=1e-12)
    # Every joint sits on the vertical line through the base, evenly spaced.
    np.testing.assert_allclose(state.p_world_joints[:, 0], base[0], atol=1e-12)
    np.testing.assert_allclose(
        state.p_world_joints[:, 1], base[1] + 0.25 * np.arange(n + 1), atol=1e-12
    )


def test_state_configuration_is_read_only(rng):
    chain = random_chain(rng, 4)
    q = rng.uniform(-1, 1, 4)
    state = chain.state(q)
    q[0] += 1.0  # the caller's array must not alias the state's q
    assert state.q[0] != q[0]
    with pytest.raises(ValueError):
        state.q[0] = 0.0


@pytest.mark.parametrize("n", SIZES)
def test_point_jacobians_match_finite_differences(n, rng):
    chain = random_chain(rng, n)
    links, t = random_points(rng, n)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, n)
        points = fk_points(chain.link_lengths, chain.base, q, links, t)
        jac = chain.state(q).point_jacobians(links, points)
        fd = central_fd(lambda x: fk_points(chain.link_lengths, chain.base, x, links, t), q)
        assert_close(jac, fd, rtol=1e-8, atol=1e-10, what="point Jacobians")
        # Joints beyond a point's link do not move it.
        for m, link in enumerate(links):
            assert np.all(jac[m][:, link + 1:] == 0.0)


@pytest.mark.parametrize("n", SIZES)
def test_ee_jacobian_matches_finite_differences(n, rng):
    chain = random_chain(rng, n)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, n)
        jac = chain.state(q).ee_jacobian()
        fd = central_fd(lambda x: fk_joints(chain.link_lengths, chain.base, x)[-1], q)
        assert_close(jac, fd, rtol=1e-8, atol=1e-10, what="end-effector Jacobian")


@pytest.mark.parametrize("n", SIZES)
def test_point_curvature_is_derivative_of_jacobian_transpose_force(n, rng):
    chain = random_chain(rng, n)
    links, t = random_points(rng, n)
    forces = rng.normal(size=(links.size, 2))

    def jt_f(x):
        # Points fixed on their links (same t), force fixed: d/dq of J(q)^T f.
        p = fk_points(chain.link_lengths, chain.base, x, links, t)
        jac = chain.state(x).point_jacobians(links, p)
        return np.einsum("mdn,md->n", jac, forces)

    for _ in range(2):
        q = rng.uniform(-np.pi, np.pi, n)
        points = fk_points(chain.link_lengths, chain.base, q, links, t)
        curv = chain.state(q).point_curvature(links, points, forces)
        fd = central_fd(jt_f, q)
        assert_close(curv, fd, rtol=1e-7, atol=1e-9, what="point curvature")
        np.testing.assert_allclose(curv, curv.T, atol=1e-12)


@pytest.mark.parametrize("n", SIZES)
def test_ee_curvature_is_derivative_of_jacobian_transpose_force(n, rng):
    chain = random_chain(rng, n)
    force = rng.normal(size=2)
    q = rng.uniform(-np.pi, np.pi, n)
    curv = chain.state(q).ee_curvature(force)
    fd = central_fd(lambda x: chain.state(x).ee_jacobian().T @ force, q)
    assert_close(curv, fd, rtol=1e-7, atol=1e-9, what="end-effector curvature")


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 15),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(1e-3, 3.0),
    curl=st.floats(0.0, 3.0),
    from_state=st.booleans(),
)
def test_motion_bound_bounds_every_axis_point_along_the_path(n, seed, scale, curl, from_state):
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, n)
    q = rng.uniform(-curl, curl, n)
    dq = scale * rng.normal(size=n)
    # Without a state the bound holds from any start; with one, along this path.
    bound = chain.motion_bound(dq, chain.state(q)) if from_state else chain.motion_bound(dq)
    assert bound.shape == (n,) and np.all(bound >= 0)
    if from_state:
        assert np.all(bound <= chain.motion_bound(dq) * (1 + 1e-12))
    ts = np.linspace(0.0, 1.0, 401)
    path = fk_path(chain.link_lengths, chain.base, q[None] + ts[:, None] * dq[None])
    s = np.linspace(0.0, 1.0, 21)
    # (T, N, S, 2) points at fixed parameters s along every link's axis.
    pts = path[:, :-1, None] + s[:, None] * (path[:, 1:, None] - path[:, :-1, None])
    moved = np.linalg.norm(pts - pts[:1], axis=-1).max(axis=2)  # (T, N)
    # A speed bound: by time t a point has moved at most t * bound.
    assert np.all(moved <= ts[:, None] * bound[None] * (1 + 1e-12) + 1e-14)
    speed = np.linalg.norm(np.gradient(pts, ts, axis=0), axis=-1).max(axis=(0, 2))
    assert np.all(speed <= bound * (1 + 1e-3) + 1e-12), (speed, bound)


def test_state_motion_bound_is_tighter_for_a_curled_chain():
    # A 30-link chain folded into a small ball: from the state, far links cannot be far
    # from the early joints, so the bound must beat the configuration-free one clearly.
    n = 30
    chain = PlanarChain(0.05, n_links=n)
    q = np.full(n, 2.9)
    dq = np.full(n, 0.01)
    tight = chain.motion_bound(dq, chain.state(q))
    loose = chain.motion_bound(dq)
    assert tight[-1] < 0.5 * loose[-1]


@pytest.mark.parametrize("n", (2, 3, 15))
def test_motion_bound_is_tight_for_a_small_turn_of_a_stretched_chain(n):
    # Turning joint 1 of a stretched chain by eps moves the tip by eps * total length to
    # first order: the bound must not be loose there (nor below it: checked above).
    chain = PlanarChain(np.linspace(0.1, 0.3, n))
    eps = 1e-6
    dq = np.zeros(n)
    dq[0] = eps
    bound = chain.motion_bound(dq)
    tip = np.linalg.norm(chain.state(dq).p_world_ee - chain.state(np.zeros(n)).p_world_ee)
    np.testing.assert_allclose(bound[-1], tip, rtol=1e-6)
    np.testing.assert_allclose(bound, eps * np.cumsum(chain.link_lengths), rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"link_lengths": [1.0]}, "robot.links"),
        ({"link_lengths": [1.0, -0.1]}, "robot.link_length"),
        ({"link_lengths": [1.0, np.nan]}, "robot.link_length"),
        ({"link_lengths": 1.0, "n_links": 3, "link_radius": -0.1}, "robot.link_radius"),
        ({"link_lengths": 1.0, "n_links": 3, "base": (0.0, np.inf)}, "robot.base"),
        ({"link_lengths": 1.0, "n_links": 2, "lower": [0.0, 1.0], "upper": [1.0, 1.0]},
         "robot.lower"),
    ],
)
def test_invalid_chain_raises_input_error_naming_the_key(kwargs, field):
    with pytest.raises(InputError) as info:
        PlanarChain(**kwargs)
    assert info.value.field == field
    assert field in str(info.value)
