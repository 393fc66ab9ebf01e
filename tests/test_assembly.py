"""Eqs. 3 and 4: the assembled joint-space gradient and Hessian.

The references are built from this file's own forward kinematics (complex-step Jacobians
of a loop over links) with each active pair's link parameters and obstacle points frozen
at the base configuration: that is what "closest points held fixed" means.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import (
    assert_close,
    build_problem,
    central_fd,
    complex_step_jacobian,
    fk_joints,
    fk_points,
    link_params,
    random_cluttered_scene,
)
from newtonapf.assembly import assemble
from newtonapf.kinematics import PlanarChain

SEEDS = (0, 1, 2, 3)


class FrozenPairs:
    """The potential's gradient with every active pair frozen on its links at q0."""

    def __init__(self, scene):
        self.sc = scene
        p = scene.problem
        ev = p.evaluate(scene.q0)
        self.ev = ev
        st = ev.state
        chain = scene.chain
        self.lengths, self.base = chain.link_lengths, chain.base
        ob = ev.prox.obstacle
        ob = ob.take(ob.rho < scene.obstacle_field.barrier.rho1)
        self.ob_link = ob.link
        self.ob_t = link_params(st.seg_a, st.seg_b, ob.link, ob.point)
        self.ob_center = ob.other_point
        self.ob_radii = np.linalg.norm(ob.point - ob.other_point, axis=1) - ob.rho
        sc_ = ev.prox.self_contacts
        self.sa_link, self.sb_link = sc_.link, sc_.other_link
        self.sa_t = link_params(st.seg_a, st.seg_b, sc_.link, sc_.point)
        self.sb_t = link_params(st.seg_a, st.seg_b, sc_.other_link, sc_.other_point)
        self.s_radii = np.linalg.norm(sc_.point - sc_.other_point, axis=1) - sc_.rho
        self.n_obstacle_pairs = len(ob)
        self.n_self_pairs = len(sc_)

    def points(self, q, links, t):
        return fk_points(self.lengths, self.base, q, links, t)

    def jac(self, q, links, t):
        return complex_step_jacobian(lambda x: self.points(x, links, t), q)  # (m, 2, nq)

    def ee_jac(self, q):
        return complex_step_jacobian(lambda x: fk_joints(self.lengths, self.base, x)[-1], q)

    def forces(self, q):
        """Cartesian gradients at the frozen points: (attraction, obstacle, self)."""
        sc = self.sc
        e = fk_joints(self.lengths, self.base, q)[-1] - sc.attraction.goal
        f_att = sc.attraction.k_att * e
        x = self.points(q, self.ob_link, self.ob_t) - self.ob_center
        s = np.linalg.norm(x, axis=1)
        du = sc.obstacle_field.barrier.derivatives(s - self.ob_radii)[1]
        f_ob = du[:, None] * x / s[:, None]
        x = self.points(q, self.sa_link, self.sa_t) - self.points(q, self.sb_link, self.sb_t)
        s = np.linalg.norm(x, axis=1)
        du = sc.self_field.barrier.derivatives(s - self.s_radii)[1]
        f_self = du[:, None] * x / s[:, None]
        return f_att, f_ob, f_self

    def limit_gradient(self, q):
        lf = self.sc.limit_field
        if lf is None:
            return np.zeros_like(q)
        lo, hi = q - lf.lower, lf.upper - q
        g = np.zeros_like(q)
        a, b = lo < lf.barrier.rho1, hi < lf.barrier.rho1
        g[a] += lf.barrier.derivatives(lo[a])[1]
        g[b] -= lf.barrier.derivatives(hi[b])[1]
        return g

    def gradient(self, q, q_jac=None, q_force=None):
        """sum J(q_jac)^T f(q_force); both default to q (then it is the frozen gradient)."""
        qj = q if q_jac is None else q_jac
        qf = q if q_force is None else q_force
        f_att, f_ob, f_self = self.forces(qf)
        g = self.ee_jac(qj).T @ f_att
        g += np.einsum("mdn,md->n", self.jac(qj, self.ob_link, self.ob_t), f_ob)
        ja = self.jac(qj, self.sa_link, self.sa_t)
        jb = self.jac(qj, self.sb_link, self.sb_t)
        g += np.einsum("mdn,md->n", ja - jb, f_self)
        return g + self.limit_gradient(qf)


@pytest.fixture(params=SEEDS, scope="module")
def frozen(request):
    scene = random_cluttered_scene(np.random.default_rng(100 + request.param), full_hessian=True)
    return FrozenPairs(scene)


def paper_problem(sc):
    """The same scene with the paper's Hessian (no curvature)."""
    return build_problem(
        sc.chain, sc.spheres.centers, sc.spheres.radii, sc.attraction.goal, sc.q0,
        limits=(sc.limit_field.barrier.rho0, sc.limit_field.barrier.rho1),
        profile=sc.obstacle_field.barrier.profile, full_hessian=False,
    ).problem


def test_scenes_have_obstacle_self_and_limit_pairs(frozen):
    assert frozen.n_obstacle_pairs >= 3
    assert frozen.n_self_pairs >= 1
    assert frozen.sc.limit_field.terms(frozen.ev.state, frozen.ev.prox) is not None
    assert frozen.ev.clearance.safe


def test_gradient_matches_finite_differences_of_total_potential(frozen):
    p = frozen.sc.problem
    q0 = frozen.sc.q0
    model = p.model(frozen.ev)
    fd = central_fd(lambda q: p.evaluate(q).value, q0, h=1e-6)
    assert_close(model.g, fd, rtol=1e-6, atol=1e-10, what="g vs FD of u")
    np.testing.assert_allclose(model.value, frozen.ev.value, rtol=1e-12)
    # And against the independent frozen-pair gradient (envelope theorem: same thing).
    assert_close(model.g, frozen.gradient(q0), rtol=1e-10, what="g vs frozen gradient")


def test_full_hessian_matches_jacobian_of_frozen_gradient(frozen):
    model = frozen.sc.problem.model(frozen.ev)
    fd = central_fd(frozen.gradient, frozen.sc.q0, h=1e-6)
    assert_close(model.hessian, fd, rtol=1e-6, what="full H vs FD of frozen g")


def test_paper_hessian_is_first_order_model_with_jacobians_frozen(frozen):
    q0 = frozen.sc.q0
    p = paper_problem(frozen.sc)
    model = p.model(p.evaluate(q0))
    assert model.curvature is None
    fd = central_fd(lambda q: frozen.gradient(q, q_jac=q0), q0, h=1e-6)
    assert_close(model.hessian, fd, rtol=1e-6, what="paper H vs FD of J(q0)^T grad u(p(q))")
    np.testing.assert_allclose(model.g, frozen.sc.problem.model(frozen.ev).g, rtol=1e-12)


def test_full_minus_paper_hessian_is_the_arm_curvature(frozen):
    q0 = frozen.sc.q0
    full = frozen.sc.problem.model(frozen.ev).hessian
    p = paper_problem(frozen.sc)
    paper = p.model(p.evaluate(q0)).hessian
    # Curvature: d/dq of J(q)^T f with the forces frozen at q0.
    curvature = central_fd(lambda q: frozen.gradient(q, q_force=q0), q0, h=1e-6)
    assert_close(full - paper, curvature, rtol=1e-6, what="H_full - H_paper vs curvature")
    assert np.linalg.norm(curvature) > 1e-3 * np.linalg.norm(full)  # not vacuous
    # The same from the robot's own point_curvature, summed over every control point:
    # obstacle points, both points of self pairs (force -f on the second), the tip.
    st = frozen.ev.state
    f_att, f_ob, f_self = frozen.forces(q0)
    ob, sp = frozen.ev.prox.obstacle, frozen.ev.prox.self_contacts
    ob = ob.take(ob.rho < frozen.sc.obstacle_field.barrier.rho1)
    api = (
        st.point_curvature(ob.link, ob.point, f_ob)
        + st.point_curvature(sp.link, sp.point, f_self)
        + st.point_curvature(sp.other_link, sp.other_point, -f_self)
        + st.ee_curvature(f_att)
    )
    assert_close(full - paper, api, rtol=1e-9, what="H_full - H_paper vs point_curvature sum")


def test_paper_and_full_hessian_agree_at_goal_with_no_contacts(rng):
    chain = PlanarChain(0.1, n_links=15, link_radius=0.01)
    q = rng.uniform(-0.4, 0.4, 15)
    goal = chain.state(q).p_world_ee
    far = np.array([[50.0, 50.0]])
    models = []
    for full in (False, True):
        sc = build_problem(chain, far, 0.1, goal, q, full_hessian=full)
        ev = sc.problem.evaluate(q)
        assert len(ev.prox.obstacle) == 0 and len(ev.prox.self_contacts) == 0
        models.append(sc.problem.model(ev))
    paper, full = models
    assert np.all(full.g == 0) and np.all(paper.g == 0)
    np.testing.assert_allclose(paper.hessian, full.hessian, atol=1e-14)
    # With the goal elsewhere the attraction's curvature makes them differ.
    sc = build_problem(chain, far, 0.1, goal + [0.3, 0.0], q, full_hessian=True)
    full_off = sc.problem.model(sc.problem.evaluate(q)).hessian
    sc = build_problem(chain, far, 0.1, goal + [0.3, 0.0], q, full_hessian=False)
    paper_off = sc.problem.model(sc.problem.evaluate(q)).hessian
    assert np.linalg.norm(full_off - paper_off) > 1e-3


def test_paper_hessian_is_eq3_sum_over_fields(frozen):
    # H = sum_k J_k^T hess_k J_k and g = sum_k J_k^T grad_k, term by term, with the field
    # terms as given: checks the factored storage and the stacking across fields.
    p = paper_problem(frozen.sc)
    ev = p.evaluate(frozen.sc.q0)
    terms = [t for f in p.fields if (t := f.terms(ev.state, ev.prox)) is not None]
    assert len(terms) == 4
    h = sum(np.einsum("mkn,mkl,mlp->np", t.jac, t.hess, t.jac) for t in terms)
    g = sum(np.einsum("mkn,mk->n", t.jac, t.grad) for t in terms)
    model = assemble(terms, p.nq)
    np.testing.assert_allclose(model.hessian, h, rtol=1e-12, atol=1e-12 * np.abs(h).max())
    np.testing.assert_allclose(model.g, g, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(model.value, sum(t.value for t in terms), rtol=1e-14)
    assert model.rows.shape[0] == sum(t.jac.shape[0] * t.jac.shape[1] for t in terms)


def test_assemble_of_nothing_is_zero():
    model = assemble([], 5)
    assert model.value == 0.0 and np.all(model.g == 0) and np.all(model.hessian == 0)
