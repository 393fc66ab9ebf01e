"""Suffix-sum assembly kernels against the direct ``B^T (D B)`` of :mod:`newtonapf.assembly`.

The reference builds every Jacobian with the robot's own ``point_jacobians`` (planar
closed form, pinocchio for spatial robots) and sums ``J^T h J`` through
:func:`newtonapf.assembly.assemble`; the kernels see only joint axes and origins.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import random_cluttered_scene
from newtonapf.assembly import assemble
from newtonapf.fields.field import Terms
from newtonapf.kernels.suffix import (
    planar_pairs_hessian,
    planar_points_hessian,
    spatial_angular_hessian,
    spatial_pairs_hessian,
    spatial_points_hessian,
)
from newtonapf.kinematics import PlanarChain
from newtonapf.kinematics.chain import spatial_chain
from newtonapf.robots import load_robot

RTOL = 1e-12


def direct(nq, jac, hess):
    """``sum J^T h J`` through the factored model: (m, k, nq) Jacobians, (m, k, k) h."""
    k = jac.shape[1]
    terms = [Terms(0.0, jac, np.zeros((jac.shape[0], k)), hess)] if jac.shape[0] else []
    return assemble(terms, nq).hessian


def close(h, ref):
    scale = max(float(np.abs(ref).max()), 1e-300)
    err = float(np.abs(h - ref).max())
    assert err <= RTOL * scale, f"max error {err:.3g} of max |H| {scale:.3g}"


def random_hess(rng, m, dim, kind="indefinite"):
    a = rng.normal(size=(m, dim, dim))
    h = a + np.swapaxes(a, 1, 2)
    if kind == "pd":
        h = a @ np.swapaxes(a, 1, 2) + 0.1 * np.eye(dim)
    return h


def unsym(rng, h):
    """The same quadratic form with an antisymmetric part added (J^T h J ignores it)."""
    a = rng.normal(size=h.shape)
    return h + (a - np.swapaxes(a, 1, 2))


# --------------------------------------------------------------------------------------
# Planar chains.
# --------------------------------------------------------------------------------------


def planar_case(rng, nq):
    chain = PlanarChain(rng.uniform(0.05, 0.4, nq), base=rng.uniform(-2, 2, 2))
    state = chain.state(rng.uniform(-np.pi, np.pi, nq))
    return chain, state


def points_on_links(rng, state, links):
    t = rng.uniform(0, 1, links.size)[:, None]
    return state.seg_a[links] + t * (state.seg_b[links] - state.seg_a[links])


@pytest.mark.parametrize("nq", (1, 2, 3, 7, 25))
@pytest.mark.parametrize("kind", ("pd", "indefinite"))
def test_planar_points_equal_direct(nq, kind, rng):
    for _ in range(3):
        chain, state = planar_case(rng, max(nq, 2))
        nq_ = chain.nq
        m = int(rng.integers(1, 40))
        links = rng.integers(0, nq_, m)
        pts = points_on_links(rng, state, links)
        pts[::3] += rng.normal(scale=0.2, size=pts[::3].shape)  # points off the axis too
        h = random_hess(rng, m, 2, kind)
        ref = direct(nq_, state.point_jacobians(links, pts), h)
        out = np.zeros((nq_, nq_))
        planar_points_hessian(state.seg_a.copy(), links.astype(np.int64), pts, unsym(rng, h), out)
        close(out, ref)


def test_planar_kernels_add_to_out(rng):
    chain, state = planar_case(rng, 6)
    links = rng.integers(0, 6, 10)
    pts = points_on_links(rng, state, links)
    h = random_hess(rng, 10, 2)
    base = rng.normal(size=(6, 6))
    out = base.copy()
    planar_points_hessian(state.seg_a.copy(), links, pts, h, out)
    close(out - base, direct(6, state.point_jacobians(links, pts), h))


def test_planar_points_on_base_and_empty_add_nothing(rng):
    chain, state = planar_case(rng, 5)
    origins = state.seg_a.copy()
    out = np.zeros((5, 5))
    planar_points_hessian(origins, np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2, 2)),
                          out)
    assert not out.any()
    # A point on the fixed base (link -1) moves with no joint; mixed with real points it
    # changes nothing.
    links = np.array([-1, 2, -1, 4])
    pts = rng.normal(size=(4, 2))
    h = random_hess(rng, 4, 2)
    planar_points_hessian(origins, links, pts, h, out)
    keep = links >= 0
    close(out, direct(5, state.point_jacobians(links[keep], pts[keep]), h[keep]))


def pair_jacobians(state, la, pa, lb, pb, nq):
    """J_a - J_b, a base point (link -1) having a zero Jacobian."""
    jac = np.zeros((la.size, pa.shape[1], nq))
    for links, pts, sign in ((la, pa, 1.0), (lb, pb, -1.0)):
        on = links >= 0
        if on.any():
            jac[on] += sign * state.point_jacobians(links[on], pts[on])
    return jac


@pytest.mark.parametrize("nq", (2, 3, 8, 30))
def test_planar_pairs_equal_direct(nq, rng):
    for _ in range(3):
        chain, state = planar_case(rng, nq)
        p = int(rng.integers(1, 60))
        la = rng.integers(-1, nq, p)
        lb = rng.integers(-1, nq, p)
        lb[: p // 4] = la[: p // 4]  # some pairs on the same link: shared columns only
        pa = points_on_links(rng, state, np.maximum(la, 0))
        pb = points_on_links(rng, state, np.maximum(lb, 0))
        h = random_hess(rng, p, 2)
        ref = direct(nq, pair_jacobians(state, la, pa, lb, pb, nq), h)
        out = np.zeros((nq, nq))
        planar_pairs_hessian(state.seg_a.copy(), la, pa, lb, pb, unsym(rng, h), out)
        close(out, ref)


def test_planar_pairs_of_nearby_points_keep_relative_accuracy(rng):
    # Self pairs sit within rho1 of each other: the shared columns a_k x (p_a - p_b) are
    # tiny, and must not be computed as a difference of two long lever arms.
    nq = 40
    chain = PlanarChain(0.015, n_links=nq, base=(100.0, -50.0))
    state = chain.state(rng.uniform(-0.3, 0.3, nq))
    la = np.arange(0, nq - 2)
    lb = la + 2
    pa = points_on_links(rng, state, la)
    pb = pa + rng.normal(scale=1e-3, size=pa.shape)
    h = random_hess(rng, la.size, 2)
    ref = direct(nq, pair_jacobians(state, la, pa, lb, pb, nq), h)
    out = np.zeros((nq, nq))
    planar_pairs_hessian(state.seg_a.copy(), la, pa, lb, pb, h, out)
    close(out, ref)


def test_planar_pairs_empty_adds_nothing(rng):
    chain, state = planar_case(rng, 4)
    out = np.zeros((4, 4))
    e = np.zeros(0, np.int64)
    planar_pairs_hessian(state.seg_a.copy(), e, np.zeros((0, 2)), e, np.zeros((0, 2)),
                         np.zeros((0, 2, 2)), out)
    assert not out.any()


@settings(max_examples=40, deadline=None)
@given(
    nq=st.integers(1, 12),
    seed=st.integers(0, 2**31),
    m=st.integers(0, 12),
)
def test_planar_kernels_property(nq, seed, m):
    rng = np.random.default_rng(seed)
    chain, state = planar_case(rng, max(nq, 2))
    nq = chain.nq
    links = rng.integers(-1, nq, m)
    pts = rng.normal(size=(m, 2))
    h = random_hess(rng, m, 2)
    keep = links >= 0
    ref = direct(nq, state.point_jacobians(links[keep], pts[keep]), h[keep])
    lb = rng.integers(-1, nq, m)
    pb = rng.normal(size=(m, 2))
    ref = ref + direct(nq, pair_jacobians(state, links, pts, lb, pb, nq), h)
    out = np.zeros((nq, nq))
    planar_points_hessian(state.seg_a.copy(), links, pts, h, out)
    planar_pairs_hessian(state.seg_a.copy(), links, pts, lb, pb, h, out)
    if np.abs(ref).max() > 0:
        close(out, ref)
    else:
        assert np.abs(out).max() <= 1e-14


def test_planar_kernels_reproduce_a_real_problem_hessian():
    # The assembled H of a cluttered planar problem (attraction, obstacles, self pairs)
    # from the fields' own contacts and task Hessians.
    for seed in (0, 1, 2):
        sc = random_cluttered_scene(np.random.default_rng(seed), n_links=15, n_obstacles=8,
                                    joint_limit=None)
        problem = sc.problem
        ev = problem.evaluate(sc.q0)
        ref = problem.model(ev).hessian
        state, prox = ev.state, ev.prox
        nq = problem.nq
        origins = state.seg_a.copy()
        out = np.zeros((nq, nq))
        att = sc.attraction.terms(state, prox)
        planar_points_hessian(origins, np.array([nq - 1]), state.p_world_ee[None], att.hess, out)
        c = prox.obstacle
        keep = c.rho < sc.obstacle_field.barrier.rho1
        t = sc.obstacle_field.terms(state, prox)
        assert keep.sum() > 0
        planar_points_hessian(origins, c.link[keep], c.point[keep], t.hess, out)
        s = prox.self_contacts
        t = sc.self_field.terms(state, prox)
        assert len(s) > 0
        planar_pairs_hessian(origins, s.link, s.point, s.other_link, s.other_point, t.hess, out)
        close(out, ref)


# --------------------------------------------------------------------------------------
# Spatial serial chains: generated chains and the iiwa14, with pinocchio's joints.
# --------------------------------------------------------------------------------------


def joint_axes_origins(robot, q):
    """((nq, 3), (nq, 3)) world axis and origin of each joint from ``data.oMi``."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    axes, origins = np.zeros((robot.nq, 3)), np.zeros((robot.nq, 3))
    local = {"JointModelRX": (1.0, 0, 0), "JointModelRY": (0, 1.0, 0), "JointModelRZ": (0, 0, 1.0)}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = jm.shortname()
        axis = np.array(local[name]) if name in local else np.asarray(jm.extract().axis)
        axes[jm.idx_v] = data.oMi[j].rotation @ axis
        origins[jm.idx_v] = data.oMi[j].translation
    return axes, origins


def moved_counts(robot):
    """(L,) number of joints moving each capsule (all the joints supporting its joint)."""
    sup = robot.model.supports
    return np.array([sum(1 for k in sup[int(j)] if k > 0) for j in robot.link_joint])


def spatial_robots():
    return [spatial_chain(2), spatial_chain(9, 0.2, 0.03), load_robot("iiwa14")]


@pytest.fixture(scope="module", params=range(3), ids=("chain2", "chain9", "iiwa14"))
def spatial_robot(request):
    return spatial_robots()[request.param]


def spatial_points(rng, state, caps, m):
    links = rng.integers(0, caps, m)
    t = rng.uniform(0, 1, m)[:, None]
    pts = state.seg_a[links] + t * (state.seg_b[links] - state.seg_a[links])
    pts += rng.normal(scale=0.05, size=pts.shape)
    return links, pts


def test_serial_chain_checks_of_the_helpers(spatial_robot, rng):
    # The helpers themselves: pinocchio's world axes and origins reproduce its point
    # Jacobians, column k = a_k x (p - o_k) for the moving joints.
    robot = spatial_robot
    q = robot.random_configuration(rng)
    axes, origins = joint_axes_origins(robot, q)
    state = robot.state(q)
    links, pts = spatial_points(rng, state, robot.n_links, 5)
    jac = state.point_jacobians(links, pts)
    moved = moved_counts(robot)[links]
    for n in range(5):
        cols = np.cross(axes, pts[n] - origins).T * (np.arange(robot.nq) < moved[n])
        np.testing.assert_allclose(jac[n], cols, atol=1e-13)


@pytest.mark.parametrize("kind", ("pd", "indefinite"))
def test_spatial_points_equal_direct(spatial_robot, kind, rng):
    robot = spatial_robot
    moved_of = moved_counts(robot)
    for _ in range(4):
        q = robot.random_configuration(rng)
        axes, origins = joint_axes_origins(robot, q)
        state = robot.state(q)
        m = int(rng.integers(1, 30))
        links, pts = spatial_points(rng, state, robot.n_links, m)
        h = random_hess(rng, m, 3, kind)
        ref = direct(robot.nq, state.point_jacobians(links, pts), h)
        out = np.zeros((robot.nq, robot.nq))
        spatial_points_hessian(axes, origins, moved_of[links], pts, unsym(rng, h), out)
        close(out, ref)


def test_spatial_pairs_equal_direct(spatial_robot, rng):
    robot = spatial_robot
    moved_of = moved_counts(robot)
    for _ in range(4):
        q = robot.random_configuration(rng)
        axes, origins = joint_axes_origins(robot, q)
        state = robot.state(q)
        p = int(rng.integers(1, 40))
        la, pa = spatial_points(rng, state, robot.n_links, p)
        lb, pb = spatial_points(rng, state, robot.n_links, p)
        lb[: p // 4] = la[: p // 4]
        if robot.self_pairs.size:
            k = rng.integers(0, len(robot.self_pairs), p // 2)
            la[p - k.size:], lb[p - k.size:] = robot.self_pairs[k].T  # the robot's own pairs
        h = random_hess(rng, p, 3)
        jac = state.point_jacobians(la, pa) - state.point_jacobians(lb, pb)
        ref = direct(robot.nq, jac, h)
        out = np.zeros((robot.nq, robot.nq))
        spatial_pairs_hessian(axes, origins, moved_of[la], pa, moved_of[lb], pb, unsym(rng, h),
                              out)
        close(out, ref)


def test_spatial_angular_equals_direct(spatial_robot, rng):
    robot = spatial_robot
    moved_of = moved_counts(robot)
    for _ in range(4):
        q = robot.random_configuration(rng)
        axes, origins = joint_axes_origins(robot, q)
        state = robot.state(q)
        links = rng.integers(0, robot.n_links, 6)
        jw = state.joint_jacobians()[robot.link_joint[links], 3:]  # pinocchio angular rows
        h = random_hess(rng, 6, 3)
        ref = direct(robot.nq, jw, h)
        out = np.zeros((robot.nq, robot.nq))
        spatial_angular_hessian(axes, moved_of[links], unsym(rng, h), out)
        close(out, ref)


def test_spatial_kernels_edge_cases(rng):
    robot = spatial_chain(4)
    q = robot.random_configuration(rng)
    axes, origins = joint_axes_origins(robot, q)
    e = np.zeros(0, np.int64)
    out = np.zeros((4, 4))
    spatial_points_hessian(axes, origins, e, np.zeros((0, 3)), np.zeros((0, 3, 3)), out)
    spatial_pairs_hessian(axes, origins, e, np.zeros((0, 3)), e, np.zeros((0, 3)),
                          np.zeros((0, 3, 3)), out)
    spatial_angular_hessian(axes, e, np.zeros((0, 3, 3)), out)
    assert not out.any()
    # Points moved by no joint (on the fixed base) add nothing; pairs with one point on
    # the base are the other point's own term.
    pts = rng.normal(size=(3, 3))
    h = random_hess(rng, 3, 3)
    spatial_points_hessian(axes, origins, np.zeros(3, np.int64), pts, h, out)
    spatial_angular_hessian(axes, np.zeros(3, np.int64), h, out)
    assert not out.any()
    moved = np.array([2, 4, 1])
    spatial_pairs_hessian(axes, origins, np.zeros(3, np.int64), pts, moved, pts[::-1], h, out)
    ref = np.zeros((4, 4))
    spatial_points_hessian(axes, origins, moved, pts[::-1], h, ref)
    close(out, ref)
    # nq = 1: a single joint, H = sum (a x (p - o))^T h (a x (p - o)).
    a = np.array([[0.0, 0.6, 0.8]])
    o = np.array([[0.1, -0.2, 0.3]])
    out1 = np.zeros((1, 1))
    spatial_points_hessian(a, o, np.ones(3, np.int64), pts, h, out1)
    lev = np.cross(a[0], pts - o[0])
    close(out1, np.array([[np.einsum("mi,mij,mj->", lev, h, lev)]]))
