"""Repulsion profiles and the task-space terms of every field, against finite differences."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from conftest import assert_close, central_fd, fd_hessian, random_cluttered_scene
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.fields import Barrier, JointLimitRepulsion, PositionAttraction
from newtonapf.kinematics import PlanarChain

PROFILES = ("paper", "paper_c1", "khatib", "paper_c2")
R0, R1, K = 0.03, 0.2, 0.7


def closed_form(profile: str, rho: np.ndarray) -> np.ndarray:
    """The profiles as the module docstring writes them, inside (rho0, rho1)."""
    x = rho - R0
    c = 1 / (R1 - R0)
    if profile == "paper":
        return K * (1 / x - c)
    if profile == "paper_c1":
        return K * (1 / x - c) + K * c * c * (rho - R1)
    if profile == "paper_c2":
        return K * (1 / x - c) + K * c * c * (rho - R1) - K * c**3 * (rho - R1) ** 2
    return 0.5 * K * (1 / x - c) ** 2


# ---------------------------------------------------------------- scalar profiles


@pytest.mark.parametrize("profile", PROFILES)
def test_profile_value_matches_its_formula(profile, rng):
    b = Barrier(R0, R1, K, profile)
    rho = rng.uniform(R0 + 1e-4, R1, 200)
    np.testing.assert_allclose(b.value(rho), closed_form(profile, rho), rtol=1e-12)
    np.testing.assert_allclose(b.derivatives(rho)[0], b.value(rho), rtol=1e-13)


@pytest.mark.parametrize("profile", PROFILES)
def test_profile_derivatives_match_finite_differences(profile, rng):
    b = Barrier(R0, R1, K, profile)
    rho = rng.uniform(R0 + 2e-3, R1 - 1e-3, 100)
    _, du, d2u = b.derivatives(rho)
    h = 1e-6 * (rho - R0)
    du_fd = (b.value(rho + h) - b.value(rho - h)) / (2 * h)
    np.testing.assert_allclose(du, du_fd, rtol=1e-6)
    d2u_fd = (b.derivatives(rho + h)[1] - b.derivatives(rho - h)[1]) / (2 * h)
    np.testing.assert_allclose(d2u, d2u_fd, rtol=1e-6)
    # Second differences of the value itself, independent of du.
    h2 = 1e-3 * (rho - R0)
    d2u_val = (b.value(rho + h2) - 2 * b.value(rho) + b.value(rho - h2)) / h2**2
    np.testing.assert_allclose(d2u, d2u_val, rtol=1e-4)


@pytest.mark.parametrize("profile", PROFILES)
def test_profile_is_zero_at_and_beyond_rho1(profile):
    b = Barrier(R0, R1, K, profile)
    beyond = np.array([R1, R1 + 1e-12, R1 + 0.01, 10.0, np.inf])
    np.testing.assert_array_equal(b.value(beyond), 0.0)
    # Continuous at rho1 from the inside.
    assert abs(float(b.value(np.array([R1 - 1e-10]))[0])) < 1e-6


@pytest.mark.parametrize("profile", ("paper_c1", "khatib", "paper_c2"))
def test_c1_profiles_have_matching_one_sided_slopes_at_rho1(profile):
    b = Barrier(R0, R1, K, profile)
    for eps in (1e-4, 1e-6, 1e-8):
        left = float(b.derivatives(np.array([R1 - eps]))[1][0])
        # Slope from the inside tends to 0 (the slope outside), linearly in eps.
        assert abs(left) < 10 * K * eps / (R1 - R0) ** 3
    h = 1e-7
    left_fd = float((b.value(np.array([R1])) - b.value(np.array([R1 - h])))[0]) / h
    right_fd = float((b.value(np.array([R1 + h])) - b.value(np.array([R1])))[0]) / h
    assert right_fd == 0.0
    assert abs(left_fd - right_fd) < 1e-4 * K / (R1 - R0) ** 2


def test_only_the_c2_profile_has_no_curvature_jump_at_rho1():
    # paper_c2's second derivative tends to 0 (its value outside) at rho1, linearly; the
    # C1 profiles' tends to 2 k c^3 (paper_c1) or k c^4 (khatib): a jump in H there.
    c = 1.0 / (R1 - R0)
    for eps in (1e-4, 1e-6):
        d2 = float(Barrier(R0, R1, K, "paper_c2").derivatives(np.array([R1 - eps]))[2][0])
        assert 0.0 < d2 < 10 * K * c**4 * eps
    d2_c1 = float(Barrier(R0, R1, K, "paper_c1").derivatives(np.array([R1 - 1e-9]))[2][0])
    np.testing.assert_allclose(d2_c1, 2 * K * c**3, rtol=1e-6)


def test_paper_c2_is_positive_decreasing_and_convex_inside_its_band(rng):
    b = Barrier(R0, R1, K, "paper_c2")
    rho = np.sort(rng.uniform(R0 + 1e-5, R1 - 1e-9, 500))
    u, du, d2u = b.derivatives(rho)
    assert np.all(u > 0) and np.all(du < 0) and np.all(d2u > 0)


def test_paper_profile_slope_jumps_by_documented_amount_at_rho1():
    b = Barrier(R0, R1, K, "paper")
    jump = K / (R1 - R0) ** 2
    left = float(b.derivatives(np.array([R1 - 1e-10]))[1][0])
    np.testing.assert_allclose(left, -jump, rtol=1e-6)
    h = 1e-7
    left_fd = float((b.value(np.array([R1])) - b.value(np.array([R1 - h])))[0]) / h
    right_fd = float((b.value(np.array([R1 + h])) - b.value(np.array([R1])))[0]) / h
    np.testing.assert_allclose(right_fd - left_fd, jump, rtol=1e-5)
    # C0 all the same.
    assert abs(float(b.value(np.array([R1 - 1e-12]))[0])) < 1e-8


@settings(max_examples=200, deadline=None)
@given(
    profile=st.sampled_from(PROFILES),
    r0=st.floats(0.0, 0.5),
    width=st.floats(1e-3, 1.0),
    gain=st.floats(1e-6, 1e3),
    frac=st.floats(0.0, 1.0, exclude_min=True),
)
def test_profiles_are_non_negative_and_decreasing_inside_influence(profile, r0, width, gain, frac):
    b = Barrier(r0, r0 + width, gain, profile)
    rho = r0 + frac * width
    assume(rho > r0)  # frac * width can round away
    with np.errstate(over="ignore"):  # u -> inf as rho -> rho0 is the point here
        u = float(b.value(np.array([rho]))[0])
        du = float(b.derivatives(np.array([rho]))[1][0])
    scale = gain / width  # the profiles' natural size, for rounding at rho1
    assert u >= -1e-12 * scale, u
    if rho < r0 + width:
        assert du <= 1e-12 * scale / width


@pytest.mark.parametrize("profile", PROFILES)
def test_profile_is_infinite_at_and_inside_rho0(profile):
    b = Barrier(R0, R1, K, profile)
    near = R0 + np.array([1e-2, 1e-4, 1e-6, 1e-9])
    u = b.value(near)
    assert np.all(np.diff(u) > 0) and u[-1] > 1e8
    np.testing.assert_array_equal(b.value(np.array([R0, R0 - 1e-9, 0.0])), np.inf)
    assert np.all(np.isposinf(b.derivatives(np.array([R0, 0.0]))[0]))


def test_zero_rho0_profile_is_infinite_at_contact():
    b = Barrier(0.0, 0.1, 1.0, "paper_c1")
    assert np.isposinf(b.value(np.array([0.0]))[0])
    assert np.isfinite(b.value(np.array([1e-9]))[0])


@pytest.mark.parametrize(
    ("kwargs", "key", "error"),
    [
        ({"rho0": 0.1, "rho1": 0.1}, "obstacles.rho1", InputError),
        ({"rho0": 0.1, "rho1": 0.05}, "obstacles.rho1", InputError),
        ({"rho0": -0.01}, "obstacles.rho0", InputError),
        ({"rho0": np.nan}, "obstacles.rho0", InputError),
        ({"rho1": np.nan}, "obstacles.rho1", InputError),
        ({"rho1": np.inf}, "obstacles.rho1", InputError),
        ({"gain": np.nan}, "obstacles.gain", InputError),
        ({"gain": 0.0}, "obstacles.gain", InputError),
        ({"gain": -1.0}, "obstacles.gain", InputError),
        ({"profile": "quadratic"}, "obstacles.repulsion", UnknownNameError),
    ],
)
def test_barrier_rejects_invalid_input_naming_the_key(kwargs, key, error):
    args = {"rho0": 0.02, "rho1": 0.15, "gain": 1.0, "profile": "paper", "name": "obstacles"}
    args.update(kwargs)
    with pytest.raises(error) as info:
        Barrier(**args)
    assert info.value.field == key
    assert key in str(info.value)
    if error is UnknownNameError:
        assert info.value.choices == sorted(PROFILES)
        assert all(p in str(info.value) for p in PROFILES)


# ---------------------------------------------------------------- task-space terms


def test_attraction_gradient_and_hessian_match_finite_differences(rng):
    chain = PlanarChain(rng.uniform(0.1, 0.3, 5))
    state = chain.state(rng.uniform(-1, 1, 5))
    field = PositionAttraction(rng.uniform(-1, 1, 2), k_att=3.7)
    terms = field.terms(state, None)

    def u(p):
        return field.value(SimpleNamespace(p_world_ee=p), None)

    p = state.p_world_ee
    assert_close(terms.grad[0], central_fd(u, p), rtol=1e-8, what="attraction grad")
    assert_close(terms.hess[0], fd_hessian(u, p, 1e-3), rtol=1e-6, what="attraction hess")
    np.testing.assert_allclose(terms.value, u(p))
    np.testing.assert_allclose(terms.jac[0], state.ee_jacobian())


def test_attraction_rejects_invalid_input():
    with pytest.raises(InputError, match="field.k_att"):
        PositionAttraction(np.zeros(2), k_att=0.0)
    with pytest.raises(InputError, match="goal.position"):
        PositionAttraction(np.array([0.0, np.nan]))


def _scene(profile, seed):
    return random_cluttered_scene(np.random.default_rng(seed), profile=profile, n_obstacles=6)


def _check_distance_terms(terms, contacts, barrier, what):
    """Each pair's grad/hess vs FD of u(|x - other| - radii) with the other point fixed."""
    assert terms is not None and len(contacts) > 0
    for m in range(len(contacts)):
        p = contacts.point[m]
        other = contacts.other_point[m]
        # Task coordinate: the control point (obstacles) or p_a - p_b (self pairs).
        x0 = p - other if contacts.other_link[m] >= 0 else p
        anchor = np.zeros_like(p) if contacts.other_link[m] >= 0 else other
        radii = np.linalg.norm(x0 - anchor) - contacts.rho[m]

        def u(x, anchor=anchor, radii=radii):
            return float(barrier.value(np.array([np.linalg.norm(x - anchor) - radii]))[0])

        gap = contacts.rho[m] - barrier.rho0
        grad_fd = central_fd(u, x0, h=1e-6 * gap)
        hess_fd = fd_hessian(u, x0, h=3e-4 * gap)
        assert_close(terms.grad[m], grad_fd, rtol=1e-6, what=f"{what} grad, pair {m}")
        assert_close(terms.hess[m], hess_fd, rtol=2e-5, what=f"{what} hess, pair {m}")


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("seed", (0, 1))
def test_obstacle_repulsion_terms_match_finite_differences(profile, seed):
    sc = _scene(profile, seed)
    ev = sc.problem.evaluate(sc.q0)
    field = sc.obstacle_field
    terms = field.terms(ev.state, ev.prox)
    c = ev.prox.obstacle
    c = c.take(c.rho < field.barrier.rho1)
    _check_distance_terms(terms, c, field.barrier, "obstacle")
    # Value: the profile summed over every pair within influence, from brute distances.
    rho = ev.prox.obstacle_rho
    expected = float(field.barrier.value(rho[rho < field.barrier.rho1]).sum())
    np.testing.assert_allclose(field.value(ev.state, ev.prox), expected, rtol=1e-12)
    np.testing.assert_allclose(terms.value, expected, rtol=1e-12)


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("seed", (0, 1))
def test_self_collision_terms_match_finite_differences(profile, seed):
    sc = _scene(profile, seed)
    ev = sc.problem.evaluate(sc.q0)
    field = sc.self_field
    terms = field.terms(ev.state, ev.prox)
    c = ev.prox.self_contacts
    _check_distance_terms(terms, c, field.barrier, "self")
    # Task Jacobian of p_a - p_b is J_a - J_b.
    ja = ev.state.point_jacobians(c.link, c.point)
    jb = ev.state.point_jacobians(c.other_link, c.other_point)
    np.testing.assert_allclose(terms.jac, ja - jb, atol=1e-14)
    np.testing.assert_allclose(
        field.value(ev.state, ev.prox), field.barrier.value(c.rho).sum(), rtol=1e-12
    )


@pytest.mark.parametrize("profile", PROFILES)
def test_joint_limit_terms_match_finite_differences(profile, rng):
    n = 6
    lower, upper = -rng.uniform(1, 2, n), rng.uniform(1, 2, n)
    field = JointLimitRepulsion(Barrier(0.05, 0.4, 0.3, profile, "joint_limits"), lower, upper)
    q = rng.uniform(lower + 0.06, upper - 0.06)
    q[0], q[1] = lower[0] + 0.1, upper[1] - 0.25  # two active limits, one of each side
    chain = PlanarChain(0.1, n_links=n, lower=lower, upper=upper)
    terms = field.terms(chain.state(q), None, full=True)

    def value(x):
        return field.value(SimpleNamespace(q=x), None)

    g = np.einsum("mkn,mk->n", terms.jac, terms.grad)
    h = np.einsum("mkn,mkl,mlp->np", terms.jac, terms.hess, terms.jac)
    assert_close(g, central_fd(value, q, h=1e-7), rtol=1e-6, what="joint-limit grad")
    assert_close(h, fd_hessian(value, q, h=1e-4), rtol=1e-4, what="joint-limit hess")
    assert np.all(terms.curvature == 0)
    # Only the limits within rho1 are active, and both sides are represented.
    margins = np.concatenate((q - lower, upper - q))
    assert terms.jac.shape[0] == int((margins < 0.4).sum()) >= 2
    np.testing.assert_allclose(terms.value, value(q))
    # Half way between the limits every margin is >= 1 rad > rho1: nothing is active.
    assert field.terms(chain.state((lower + upper) / 2), None) is None
    assert field.value(chain.state((lower + upper) / 2), None) == 0.0
