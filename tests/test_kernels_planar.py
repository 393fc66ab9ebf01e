"""The compiled planar path against the NumPy reference path, and its fall-backs.

Every comparison builds the same problem twice from the same parts: once with the
default backend (numba) and once with ``NEWTONAPF_KERNELS=numpy``, which selects the
readable per-field implementation that the rest of the suite checks against finite
differences and brute force.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from conftest import (
    assert_close,
    build_problem,
    central_fd,
    random_cluttered_scene,
)
from newtonapf.errors import UnknownNameError
from newtonapf.fields import Barrier, Field, ObstacleRepulsion, PositionAttraction
from newtonapf.geometry.proximity import World
from newtonapf.kernels import backend_name, compile_problem
from newtonapf.kinematics import PlanarChain
from newtonapf.problem import Problem
from newtonapf.solver import SolverSettings, solve
from newtonapf.solver.newton import newton_step
from newtonapf.solver.run import default_damping
from newtonapf.solver.safety import step_is_safe

PROFILES = ("paper", "paper_c1", "khatib", "paper_c2")


def rebuild(problem: Problem, monkeypatch, backend: str) -> Problem:
    """The same problem, built again with the given backend."""
    monkeypatch.setenv("NEWTONAPF_KERNELS", backend)
    try:
        return Problem(
            problem.robot, problem.world, problem.attraction,
            problem.fields[len(problem.goal_fields):], problem.rho0, problem.self_rho0,
            problem.full_hessian, tuple(problem.goal_fields[1:]),
        )
    finally:
        monkeypatch.delenv("NEWTONAPF_KERNELS")


def twins(problem: Problem, monkeypatch) -> tuple[Problem, Problem]:
    """(compiled, reference) versions of ``problem``."""
    fast = rebuild(problem, monkeypatch, "numba")
    ref = rebuild(problem, monkeypatch, "numpy")
    assert fast._kernel is not None and ref._kernel is None
    return fast, ref


def near_configurations(problem: Problem, q0: np.ndarray, rng, count: int, spread: float):
    """Up to ``count`` safe configurations near q0 (q0 first)."""
    out = [q0]
    for _ in range(50 * count):
        if len(out) == count:
            break
        q = q0 + rng.normal(0.0, spread, q0.shape)
        if problem.evaluate(q, value=False).clearance.safe:
            out.append(q)
    return out


def compare_evaluations(fast: Problem, ref: Problem, q: np.ndarray) -> None:
    """Value, clearances, g, H, rows and scale of both paths at q."""
    ef, er = fast.evaluate(q), ref.evaluate(q)
    assert ef.clearance.safe == er.clearance.safe
    if np.isfinite(er.value):
        assert ef.value == pytest.approx(er.value, rel=1e-12, abs=1e-15)
    else:
        assert ef.value == er.value
    cf, cr = ef.clearance, er.clearance
    np.testing.assert_allclose(cf.pairs, cr.pairs, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cf.self_pairs, cr.self_pairs, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cf.joints, cr.joints, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cf.links, cr.links, rtol=1e-12, atol=1e-14)
    assert cf.minimum == pytest.approx(cr.minimum, rel=1e-12, abs=1e-14)
    np.testing.assert_array_equal(ef.state.p_world_joints.shape, er.state.p_world_joints.shape)
    np.testing.assert_allclose(ef.state.p_world_joints, er.state.p_world_joints, atol=1e-14)
    if not er.clearance.safe:
        return
    mf, mr = fast.model(ef), ref.model(er)
    assert mf.value == pytest.approx(mr.value, rel=1e-12)
    assert_close(mf.g, mr.g, 1e-10, 1e-15, "g")
    assert_close(mf.hessian, mr.hessian, 1e-9, 1e-15, "H")
    assert mf.rows.shape == mr.rows.shape
    assert_close(mf.rows.T @ mf.drows, mr.rows.T @ mr.drows, 1e-9, 1e-15, "B^T D B")
    assert mf.scale == pytest.approx(mr.scale, rel=1e-12)
    gf, gr = fast.model(ef, hessian=False), ref.model(er, hessian=False)
    assert_close(gf.g, gr.g, 1e-10, 1e-15, "g without H")
    assert gf.rows.shape == gr.rows.shape == (0, fast.nq)


def test_the_compiled_path_is_the_default(rng):
    sc = random_cluttered_scene(rng, 6, 4)
    assert backend_name() == "numba"
    assert sc.problem._kernel is not None


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_planar_paths_agree_at_random_configurations(profile, seed, monkeypatch):
    rng = np.random.default_rng(seed)
    sc = random_cluttered_scene(rng, 12, 8, profile=profile)
    fast, ref = twins(sc.problem, monkeypatch)
    qs = near_configurations(ref, sc.q0, rng, 8, 0.05)
    assert len(qs) >= 4
    for q in qs:
        compare_evaluations(fast, ref, q)


def test_active_sets_are_exercised(monkeypatch):
    """The seeded scenes above really have active obstacle, self and limit terms."""
    sc = random_cluttered_scene(np.random.default_rng(0), 12, 8)
    fast, ref = twins(sc.problem, monkeypatch)
    ev = ref.evaluate(sc.q0)
    assert len(ev.prox.obstacle) >= 3 and len(ev.prox.self_contacts) >= 1
    q = sc.q0.copy()
    q[3] = sc.chain.upper[3] - 0.1  # within the limit field's rho1 = 0.4
    q[5] = sc.chain.lower[5] + 0.2
    if ref.evaluate(q).clearance.safe:
        compare_evaluations(fast, ref, q)
        assert ref.model(ref.evaluate(q)).rows.shape[0] > 2 * (
            len(ev.prox.obstacle) + len(ev.prox.self_contacts)
        )


def test_unsafe_configurations_are_infinite_on_both_paths(monkeypatch):
    chain = PlanarChain(0.3, 3, link_radius=0.02)
    q = np.array([0.0, 0.0, 0.0])
    # A circle on link 2's axis: inside every forbidden zone.
    sc = build_problem(chain, np.array([[0.45, 0.0], [2.0, 2.0]]), np.array([0.01, 0.1]),
                       np.array([0.5, 0.5]), q)
    fast, ref = twins(sc.problem, monkeypatch)
    compare_evaluations(fast, ref, q)
    assert fast.evaluate(q).value == np.inf


def test_self_pairs_beyond_reach_keep_the_broad_phase_bound(monkeypatch):
    """Far pairs hold the same lower bound on both paths, never above the true distance."""
    chain = PlanarChain(0.2, 12, link_radius=0.01)
    q = np.full(12, 0.3)
    sc = build_problem(chain, np.array([[5.0, 5.0]]), 0.0, np.array([0.5, 0.5]), q)
    fast, ref = twins(sc.problem, monkeypatch)
    cf = fast.evaluate(q).clearance.self_pairs
    cr = ref.evaluate(q).clearance.self_pairs
    np.testing.assert_allclose(cf, cr, rtol=1e-12, atol=1e-14)
    exact = World(chain, []).proximity(chain.state(q), 0.0, np.inf).self_rho - ref.self_rho0
    assert np.all(cf <= exact + 1e-12)
    assert np.any(cf < exact - 1e-3)  # some pairs really are only bounded


def test_compiled_derivatives_match_finite_differences(monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(3), 8, 6)
    fast = rebuild(sc.problem, monkeypatch, "numba")
    q = sc.q0
    g = fast.model(fast.evaluate(q)).g
    fd = central_fd(lambda x: fast.evaluate(x).value, q, 1e-6)
    assert_close(g, fd, 1e-6, 1e-9, "g vs finite differences")


@pytest.mark.parametrize("step", ["paper", "safeguarded"])
@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
def test_runs_are_identical_on_both_paths(step, method, monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(4), 10, 6)
    fast, ref = twins(sc.problem, monkeypatch)
    settings = SolverSettings(method=method, step=step, max_iterations=30, alpha=0.02)
    # A random goal, maybe out of reach: the paths are compared all the same.
    rf, rr = (solve(fast, sc.q0, settings, check_goal=False),
              solve(ref, sc.q0, settings, check_goal=False))
    assert rf.iterations == rr.iterations and rf.reason == rr.reason
    assert rf.safety_cuts == rr.safety_cuts
    assert_close(rf.q, rr.q, 1e-9, 1e-12, "iterates")
    assert_close(rf.potential, rr.potential, 1e-9, 1e-12, "potential")
    np.testing.assert_allclose(rf.damping, rr.damping, rtol=1e-6, atol=1e-15)


def test_newton_steps_agree(monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(5), 15, 10)
    fast, ref = twins(sc.problem, monkeypatch)
    for step in ("paper", "safeguarded"):
        d = default_damping(step)
        sf = newton_step(fast.model(fast.evaluate(sc.q0)), d)
        sr = newton_step(ref.model(ref.evaluate(sc.q0)), d)
        assert_close(sf.dq, sr.dq, 1e-9, 1e-14, f"{step} step")
        assert sf.damping == pytest.approx(sr.damping, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_step_check_verdicts_agree_on_random_steps(seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    sc = random_cluttered_scene(rng, 10, 8)
    fast, ref = twins(sc.problem, monkeypatch)
    ef, er = fast.evaluate(sc.q0), ref.evaluate(sc.q0)
    outcomes = set()
    for scale in (0.01, 0.05, 0.2, 0.6, 1.5):
        for _ in range(4):
            dq = rng.normal(0.0, scale, sc.q0.shape)
            okf, endf, nf = step_is_safe(fast, ef, dq)
            okr, endr, nr = step_is_safe(ref, er, dq)
            assert (okf, nf) == (okr, nr)
            outcomes.add(okf)
            if okf:
                np.testing.assert_allclose(endf.clearance.pairs, endr.clearance.pairs,
                                           rtol=1e-12, atol=1e-14)
                assert endf.value == pytest.approx(endr.value, rel=1e-12)
    assert outcomes == {True, False}


@pytest.mark.parametrize("frac", [0.3, 0.5, 0.8])
def test_both_paths_reject_jumping_over_a_thin_obstacle(frac, monkeypatch):
    """A point obstacle that the link passes through mid-step, clear at both ends."""
    chain = PlanarChain(0.5, 2)
    q0 = np.array([0.0, 0.0])
    dq = np.array([1.0, 0.0])
    angle = frac * dq[0]
    c = 0.8 * np.array([np.cos(angle), np.sin(angle)])  # on link 2's path, mid-sweep
    sc = build_problem(chain, c[None], 0.0, np.array([0.0, 1.0]), q0, rho0=0.01, rho1=0.05,
                       self_collision=False)
    fast, ref = twins(sc.problem, monkeypatch)
    for p in (fast, ref):
        assert p.evaluate(q0).clearance.safe and p.evaluate(q0 + dq).clearance.safe
        ok, end, evals = step_is_safe(p, p.evaluate(q0), dq)
        assert not ok and end is None and evals >= 1


def test_both_paths_reject_a_link_sweeping_through_another(monkeypatch):
    """Link 3's tip swings through link 1 (below it mid-step) and ends clear above it."""
    chain = PlanarChain(np.array([1.0, 0.5, 0.7]), link_radius=0.0)
    q0 = np.array([0.0, 2.0, -2.5])
    dq = np.array([0.0, 0.0, -2.1])
    sc = build_problem(chain, np.array([[9.0, 9.0]]), 0.0, np.array([0.0, 1.0]), q0,
                       self_rho0=0.01, self_rho1=0.03)
    fast, ref = twins(sc.problem, monkeypatch)
    for p in (fast, ref):
        assert p.evaluate(q0).clearance.safe and p.evaluate(q0 + dq).clearance.safe
        # The straight path does cross link 1: some intermediate pose is unsafe.
        mids = [p.evaluate(q0 + t * dq, value=False).clearance.safe for t in np.linspace(0, 1, 101)]
        assert not all(mids)
        ok, _, _ = step_is_safe(p, p.evaluate(q0), dq)
        assert not ok


def test_lazy_proximity_is_the_reference_query(monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(6), 10, 6)
    fast, ref = twins(sc.problem, monkeypatch)
    pf, pr = fast.evaluate(sc.q0).prox, ref.evaluate(sc.q0).prox
    assert len(pf.obstacle) == len(pr.obstacle) > 0
    np.testing.assert_allclose(pf.obstacle.rho, pr.obstacle.rho, rtol=1e-12)
    np.testing.assert_allclose(pf.self_rho, pr.self_rho, rtol=1e-12)


class Nudge(Field):
    """A user's own field: a linear pull of joint 1, ``u = c q_1``."""

    def __init__(self, c: float) -> None:
        self.c = c

    def value(self, state, prox):
        return self.c * float(state.q[0])

    def terms(self, state, prox, full=False):
        from newtonapf.fields.field import Terms

        nq = state.q.shape[0]
        jac = np.zeros((1, 1, nq))
        jac[0, 0, 0] = 1.0
        return Terms(self.value(state, prox), jac, np.array([[self.c]]), np.zeros((1, 1, 1)),
                     np.zeros((nq, nq)) if full else None)


class MyRepulsion(ObstacleRepulsion):
    """A subclass of a built-in field may override anything: not compiled."""


def test_unsupported_problems_fall_back_to_the_reference_path(rng):
    sc = random_cluttered_scene(rng, 6, 4)
    p = sc.problem
    base = dict(robot=p.robot, world=p.world, attraction=p.attraction, rho0=p.rho0,
                self_rho0=p.self_rho0)
    rest = p.fields[1:]
    full = Problem(fields=rest, full_hessian=True, **base)
    assert full._kernel is None
    own = Problem(fields=[*rest, Nudge(0.3)], **base)
    assert own._kernel is None
    sub = Problem(fields=[MyRepulsion(Barrier(0.02, 0.15, 1e-3)), *rest[1:]], **base)
    assert sub._kernel is None
    # The user's field really contributes through the general path.
    plain = Problem(fields=rest, **base)
    g0 = plain.model(plain.evaluate(sc.q0)).g
    g1 = own.model(own.evaluate(sc.q0)).g
    assert g1[0] - g0[0] == pytest.approx(0.3, rel=1e-9)
    assert np.allclose(g1[1:], g0[1:])
    r = solve(own, sc.q0, SolverSettings(max_iterations=5), check_goal=False)  # random goal
    assert r.iterations >= 1


def test_numpy_backend_and_unknown_names(rng, monkeypatch):
    sc = random_cluttered_scene(rng, 6, 4)
    monkeypatch.setenv("NEWTONAPF_KERNELS", "numpy")
    assert compile_problem(sc.problem) is None
    monkeypatch.setenv("NEWTONAPF_KERNELS", "fortran")
    with pytest.raises(UnknownNameError):
        backend_name()


def test_a_problem_evaluated_from_several_threads(monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(7), 12, 8)
    fast, ref = twins(sc.problem, monkeypatch)
    qs = near_configurations(ref, sc.q0, np.random.default_rng(8), 12, 0.01)
    assert len(qs) >= 6
    expected = [ref.model(ref.evaluate(q)).g for q in qs]
    results: list = [None] * len(qs)

    def work(k):
        for _ in range(20):
            results[k] = fast.model(fast.evaluate(qs[k])).g

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(qs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for got, want in zip(results, expected, strict=True):
        assert_close(got, want, 1e-10, 1e-15, "threaded g")


def test_no_obstacles_and_no_self_pairs(monkeypatch):
    chain = PlanarChain(0.3, 4, lower=np.full(4, -2.0), upper=np.full(4, 2.0))
    world = World(chain, [], self_collision=False)
    p = Problem(chain, world, PositionAttraction(np.array([0.4, 0.6])), [], 0.01)
    fast, ref = twins(p, monkeypatch)
    q = np.array([0.3, -0.2, 0.5, 0.1])
    compare_evaluations(fast, ref, q)
    assert fast.evaluate(q).clearance.links.tolist() == [np.inf] * 4


def test_moved_obstacles_are_seen_after_world_update(monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(12), 10, 6)
    fast, ref = twins(sc.problem, monkeypatch)
    before = fast.evaluate(sc.q0).clearance.pairs.copy()
    world = sc.problem.world
    moved = world.obstacle_positions() + np.array([0.03, -0.02])
    world.update(positions=moved)
    compare_evaluations(fast, ref, sc.q0)
    assert not np.allclose(fast.evaluate(sc.q0).clearance.pairs, before)


def test_wrong_lengths_are_refused_not_read_out_of_bounds(rng):
    from newtonapf.errors import InputError

    sc = random_cluttered_scene(rng, 6, 4)
    p = sc.problem
    with pytest.raises(InputError):
        p.evaluate(np.zeros(5))
    with pytest.raises(InputError):
        p.evaluate(np.full(6, np.nan))
    with pytest.raises(InputError, match="step"):
        step_is_safe(p, p.evaluate(sc.q0), np.zeros(7))


def test_row_pool_never_shares_live_memory_and_reuses_dead():
    from newtonapf.kernels.pool import RowPool

    pool = RowPool()
    a = pool.zeros(300, 200)
    a[:] = 1.0
    b = pool.zeros(300, 200)
    assert not np.shares_memory(a, b) and not b.any()
    address = a.__array_interface__["data"][0]
    del a
    c = pool.zeros(250, 200)  # the first buffer is free again: reused, and zeroed
    assert c.__array_interface__["data"][0] == address and not c.any()
    assert not np.shares_memory(c, b)
    small = pool.zeros(3, 4)
    assert small.shape == (3, 4) and not small.any()


def test_a_new_goal_is_seen_by_the_compiled_path(monkeypatch):
    sc = random_cluttered_scene(np.random.default_rng(13), 10, 6)
    fast, ref = twins(sc.problem, monkeypatch)
    before = fast.model(fast.evaluate(sc.q0)).g
    sc.problem.set_goal(sc.problem.attraction.goal + np.array([0.3, -0.1]))
    compare_evaluations(fast, ref, sc.q0)
    assert not np.allclose(fast.model(fast.evaluate(sc.q0)).g, before)
