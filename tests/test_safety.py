"""Continuous collision checking of joint steps, and the runs built on it.

Every approved step is re-checked by dense sampling of its straight joint path with this
suite's own forward kinematics and brute-force distances.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from conftest import build_problem, chain_clearances, chain_self_distances_exact
from newtonapf.fields import PositionAttraction
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.problem import Problem
from newtonapf.solver import SolverSettings, solve
from newtonapf.solver.safety import step_is_safe


def point_scene(rng, n, m, self_collision, rho0=None, limits=True):
    """A chain among m point obstacles, at a random collision-free configuration."""
    lim = 2.6
    chain = PlanarChain(
        rng.uniform(0.05, 0.15, n), link_radius=rng.uniform(0.0, 0.02),
        lower=np.full(n, -lim) if limits else None, upper=np.full(n, lim) if limits else None,
    )
    rho0 = float(rng.uniform(0.0, 0.05)) if rho0 is None else rho0
    reach = chain.link_lengths.sum()
    for _ in range(1000):
        centers = rng.uniform(-reach, reach, (m, 2))
        q = rng.uniform(-2.0, 2.0, n)
        sc = build_problem(
            chain, centers, 0.0, rng.uniform(-0.5, 0.5, 2), q, rho0=rho0, rho1=rho0 + 0.1,
            self_collision=self_collision, self_rho0=0.005, self_rho1=0.05,
        )
        ev = sc.problem.evaluate(q)
        if ev.clearance.safe:
            return sc, ev
    raise RuntimeError("no collision-free start")  # pragma: no cover


def path_clearance(sc, q, dq, self_check):
    """Minimum sampled clearance along q + t dq (obstacles, and self pairs if asked)."""
    p = sc.problem
    bound = float(sc.chain.motion_bound(dq).max())
    n_t = int(np.clip(bound / 2e-4, 200, 6000))  # at most 0.2 mm between samples
    ts = np.linspace(0.0, 1.0, n_t)
    qs = q[None] + ts[:, None] * dq[None]
    c = chain_clearances(sc.chain, qs, sc.spheres.centers, sc.spheres.radii) - p.rho0
    worst = float(c.min())
    if self_check and sc.world.pairs.size:
        d = chain_self_distances_exact(sc.chain, qs[:: max(1, n_t // 1000)], sc.world.pairs)
        worst = min(worst, float((d - p.self_rho0).min()))
    return worst


def check_random_steps(seed, n_steps=6):
    """Run random big steps; return (approved, rejected, rejected_with_clear_end) counts."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 16))
    self_collision = bool(rng.integers(0, 2))
    sc, ev = point_scene(rng, n, int(rng.integers(5, 25)), self_collision)
    q = ev.state.q
    counts = np.zeros(3, dtype=int)
    for _ in range(n_steps):
        dq = rng.normal(size=n) * rng.uniform(0.02, 1.5)
        ok, end, _ = step_is_safe(sc.problem, ev, dq)
        if ok:
            counts[0] += 1
            worst = path_clearance(sc, q, dq, self_collision)
            assert worst > 0, f"approved a step whose path reaches rho0 (clearance {worst})"
            np.testing.assert_allclose(end.state.q, q + dq, atol=1e-15)
            assert end.clearance.safe
        else:
            counts[1] += 1
            end_ev = sc.problem.evaluate(q + dq)
            counts[2] += bool(end_ev.clearance.safe)
    return counts


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
@example(seed=20499)  # a start 0.2 mm from a self pair's forbidden zone
def test_approved_steps_never_cross_rho0(seed):
    check_random_steps(seed, n_steps=4)


def test_random_steps_exercise_both_outcomes():
    # The property above is vacuous unless steps get approved, and rejected for a path
    # that crosses a forbidden zone while ending outside one.
    total = sum(check_random_steps(seed, n_steps=6) for seed in range(10))
    approved, rejected, clear_end = total
    assert approved >= 10 and rejected >= 10 and clear_end >= 3, total


@pytest.mark.parametrize("frac", (0.55, 0.83, 0.99, 0.9999))
@pytest.mark.parametrize("joint", (0, 1))
def test_rejects_a_step_that_jumps_over_a_point_obstacle(frac, joint):
    # A stretched 0.9 m arm turns joint 1 (or 2) by 90 degrees; a point obstacle sits on
    # the swept arc, at `frac` of the arm beyond the turning joint. Near the tip the
    # motion bound is nearly the point's true speed, so an advancement that trusts a
    # bound even slightly too small overshoots the obstacle and lands clear beyond it.
    chain = PlanarChain(0.3, n_links=3)
    pivot = 0.3 * joint
    reach = frac * (0.9 - pivot)
    obstacle = np.array([[pivot, 0.0]]) + reach * np.array([[np.cos(np.pi / 4),
                                                             np.sin(np.pi / 4)]])
    q = np.zeros(3)
    sc = build_problem(chain, obstacle, 0.0, np.array([0.0, 0.9]), q, rho0=0.0, rho1=0.05,
                       self_collision=False)
    ev = sc.problem.evaluate(q)
    dq = np.zeros(3)
    dq[joint] = np.pi / 2
    # Both ends are clear; half way the arm passes straight through the obstacle.
    assert ev.clearance.minimum > 0.2
    assert sc.problem.evaluate(q + dq).clearance.minimum > 0.2
    ok, end, _ = step_is_safe(sc.problem, ev, dq)
    assert not ok and end is None
    # A fraction of it that stops short of the obstacle (at 45 - 10 degrees) is fine.
    ok, end, _ = step_is_safe(sc.problem, ev, dq * 35 / 90)
    assert ok and end is not None


def test_rejects_a_step_that_leaves_joint_limits():
    chain = PlanarChain(0.1, n_links=4, lower=np.full(4, -1.0), upper=np.full(4, 1.0))
    q = np.array([0.5, -0.2, 0.3, 0.9])
    sc = build_problem(chain, np.array([[10.0, 10.0]]), 0.0, np.zeros(2), q,
                       self_collision=False)
    ev = sc.problem.evaluate(q)
    assert not step_is_safe(sc.problem, ev, np.array([0.0, 0.0, 0.0, 0.2]))[0]
    assert not step_is_safe(sc.problem, ev, np.array([-1.6, 0.0, 0.0, 0.0]))[0]
    assert step_is_safe(sc.problem, ev, np.array([-1.4, 0.0, 0.0, 0.05]))[0]


@pytest.mark.parametrize("self_collision", (False, True))
@pytest.mark.parametrize("seed", range(4))
def test_approves_small_steps_in_open_space(seed, self_collision):
    rng = np.random.default_rng(seed)
    n = 12
    chain = PlanarChain(0.1, n_links=n, link_radius=0.01)
    q = rng.uniform(-0.3, 0.3, n)
    far = np.array([[30.0, 0.0], [-30.0, 5.0]])
    sc = build_problem(chain, far, 0.5, np.zeros(2), q, self_collision=self_collision)
    ev = sc.problem.evaluate(q)
    dq = rng.normal(size=n) * 0.01
    ok, end, evals = step_is_safe(sc.problem, ev, dq)
    assert ok
    np.testing.assert_allclose(end.state.q, q + dq, atol=1e-15)
    if not self_collision:
        # Nothing nearby: the first bound already covers the whole step.
        assert evals == 1


# ------------------------------------------------------------------------ run level


def run_scene(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 14))
    chain = PlanarChain(1.0 / n, n_links=n, link_radius=0.01,
                        lower=np.full(n, -2.5), upper=np.full(n, 2.5))
    q0 = rng.uniform(-0.3, 0.3, n)
    q0[0] = np.pi / 2
    goal = np.array([rng.uniform(0.3, 0.8), rng.uniform(0.1, 0.6)])
    for _ in range(1000):
        # Circles between the arm and the goal, where the runs have to squeeze past.
        m = int(rng.integers(3, 8))
        centers = rng.uniform([0.0, 0.0], [0.9, 0.9], (m, 2))
        radii = rng.uniform(0.02, 0.08, m)
        if np.any(np.linalg.norm(centers - goal, axis=1) < radii + 0.1):
            continue
        sc = build_problem(chain, centers, radii, goal, q0, rho0=0.02, rho1=0.12,
                           limits=(0.05, 0.3))
        if sc.problem.evaluate(q0).clearance.minimum > 0.01:
            return sc
    raise RuntimeError("no start")  # pragma: no cover


COMBOS = [(m, s) for m in ("newton", "gd", "momentum") for s in ("paper", "safeguarded")]


@pytest.mark.parametrize(("method", "step"), COMBOS)
@pytest.mark.parametrize("seed", range(2))
def test_runs_never_record_collisions_or_nan(method, step, seed):
    sc = run_scene(seed)
    settings = SolverSettings(method=method, step=step, max_iterations=120, alpha=0.05,
                              max_step=0.3, stop_at_goal=False)
    res = solve(sc.problem, sc.q0, settings)
    arrays = [res.q, res.p_ee, res.potential, res.clearance_links, res.clearance_last_link,
              res.clearance_self, res.joint_margin, res.step_norm, res.damping]
    for a in arrays:
        assert not np.any(np.isnan(a))
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.potential))
    assert np.all(res.clearance_links > 0) and np.all(res.clearance_self > 0)
    assert np.all(res.joint_margin >= 0)
    # Independently of what the run recorded: every iterate, and the straight path
    # between consecutive iterates, is clear of every forbidden zone.
    assert res.q.shape[0] == res.iterations + 1 >= 2
    ts = np.linspace(0.0, 1.0, 9)
    qs = (res.q[:-1, None] + ts[None, :, None] * np.diff(res.q, axis=0)[:, None]).reshape(
        -1, sc.chain.nq
    )
    c = chain_clearances(sc.chain, qs, sc.spheres.centers, sc.spheres.radii) - sc.problem.rho0
    assert c.min() > 0, c.min()
    d = chain_self_distances_exact(sc.chain, qs, sc.world.pairs)
    assert d.min() > sc.problem.self_rho0
    lo, hi = sc.chain.lower, sc.chain.upper
    assert np.all(res.q >= lo) and np.all(res.q <= hi)
    # The recorded clearances are the true ones at the iterates.
    true = chain_clearances(sc.chain, res.q, sc.spheres.centers, sc.spheres.radii)
    np.testing.assert_allclose(res.clearance_links, true.min(axis=2) - sc.problem.rho0,
                               atol=1e-9)


def test_hard_self_collision_check_without_repulsion_field_has_no_false_alarm():
    chain = PlanarChain(0.1, n_links=3)
    q = np.array([0.0, 1.4, 1.4])  # links 1 and 3 are 0.1 m apart
    true = World(chain, [], True).proximity(chain.state(q), 0.0, np.inf).self_rho
    assert true[0] > 0.09
    world = World(chain, [], self_collision=True)
    problem = Problem(chain, world, PositionAttraction(np.zeros(2)), [], rho0=0.0,
                      self_rho0=0.03)
    assert problem.evaluate(q).clearance.safe
    problem.check_start(q)
