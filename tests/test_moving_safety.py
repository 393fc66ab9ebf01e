"""The continuous check of a control tick while the obstacles move."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import build_problem
from newtonapf.control import Controller
from newtonapf.control.motion import ConstantVelocity, WorldMotion
from newtonapf.control.simulate import simulate
from newtonapf.kinematics import PlanarChain
from newtonapf.solver.safety import step_is_safe


def _upright(center, speed=(0.0, 0.0)):
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    sc = build_problem(chain, np.array([center]), 0.05, np.array([0.3, 0.8]), q0, rho0=0.02,
                       self_collision=False)
    sc.problem.world.update(velocities=np.array([speed], dtype=float))
    return sc


def test_an_obstacle_that_arrives_within_the_tick_is_refused():
    # Link 2 lies on x = 0; the circle's surface is 5 mm outside rho0 and comes in at
    # 10 m/s: within a 1 ms tick it travels 10 mm, through the forbidden zone.
    sc = _upright((0.05 + 0.02 + 0.005, 0.4), speed=(-10.0, 0.0))
    problem = sc.problem
    ev = problem.evaluate(sc.q0)
    dq = np.full(4, 1e-6)
    before = problem.world.obstacle_positions().copy()
    static, _, _ = step_is_safe(problem, ev, dq)
    moving, end, _ = step_is_safe(problem, ev, dq, duration=1e-3)
    assert static and not moving and end is None
    np.testing.assert_array_equal(problem.world.obstacle_positions(), before)
    # Going away, or too slow to arrive, the same tick is clear.
    problem.world.update(velocities=np.array([[10.0, 0.0]]))
    assert step_is_safe(problem, ev, dq, duration=1e-3)[0]
    problem.world.update(velocities=np.array([[-4.0, 0.0]]))
    assert step_is_safe(problem, ev, dq, duration=1e-3)[0]


def test_a_tick_that_advances_measures_with_the_obstacles_moved_and_puts_them_back():
    # 15 mm out, sliding along link 2 at 20 m/s for 1 ms: the bound alone (20 mm of
    # approach) cannot prove the tick, so the check advances and re-measures with the
    # circle moved; sliding, it never comes nearer, and the tick passes.
    sc = _upright((0.05 + 0.02 + 0.015, 0.38), speed=(0.0, 20.0))
    problem = sc.problem
    ev = problem.evaluate(sc.q0)
    before = problem.world.obstacle_positions().copy()
    ok, end, evals = step_is_safe(problem, ev, np.full(4, 1e-6), duration=1e-3)
    assert ok and evals > 1
    assert end.clearance.pairs[1, 0] == pytest.approx(ev.clearance.pairs[1, 0], abs=1e-4)
    np.testing.assert_array_equal(problem.world.obstacle_positions(), before)
    # Coming straight in instead, the same clearance is not enough.
    problem.world.update(velocities=np.array([[-20.0, 0.0]]))
    assert not step_is_safe(problem, ev, np.full(4, 1e-6), duration=1e-3)[0]
    np.testing.assert_array_equal(problem.world.obstacle_positions(), before)


def _clearance_between(problem, motion, q_a, q_b, t_a, dt, k=6):
    """Smallest clearance at k fractions strictly inside one tick (exact distances)."""
    out = np.inf
    for f in np.linspace(0.0, 1.0, k + 2)[1:-1]:
        motion.apply(t_a + f * dt)
        ev = problem.evaluate(q_a + f * (q_b - q_a), value=False)
        out = min(out, ev.clearance.minimum)
    return out


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_no_accepted_tick_crosses_rho0_among_moving_circles(seed):
    rng = np.random.default_rng(seed)
    chain = PlanarChain(0.2, n_links=6)
    q0 = np.array([np.pi / 2, -0.3, -0.3, -0.3, -0.3, -0.3])
    centers, speeds = [], []
    state = chain.state(q0)
    while len(centers) < 3:
        c = rng.uniform([-1.0, -0.2], [1.2, 1.3])
        # Paths stay 0.5 m from the base; start clear of the arm by 0.1 m.
        v = rng.normal(size=2)
        v *= rng.uniform(0.05, 0.5) / np.linalg.norm(v)
        ends = [c, c + 0.5 * v]
        if min(np.linalg.norm(e) for e in ends) < 0.5:
            continue
        # Every point of every link (at 1 cm spacing), not only the joints.
        f = np.linspace(0.0, 1.0, 21)[:, None, None]
        points = state.seg_a + f * (state.seg_b - state.seg_a)
        d = np.min(np.linalg.norm(points - c, axis=-1))
        if d < 0.25:
            continue
        centers.append(c)
        speeds.append(v)
    sc = build_problem(chain, np.array(centers), 0.05, np.array([0.6, 0.6]), q0, rho0=0.02,
                       self_collision=True)
    problem = sc.problem
    motion = WorldMotion(problem.world, {
        i: ConstantVelocity(centers[i], speeds[i]) for i in range(3)
    })
    c = Controller(problem, rate=200.0)
    res = simulate(problem, q0, c, motion=motion, duration=0.5, tolerance=1e-6)
    assert np.all(np.isfinite(res.q))
    for k in range(res.ticks):
        if res.recovery[k]:
            continue
        between = _clearance_between(problem, motion, res.q[k], res.q[k + 1], res.t[k], c.dt)
        assert between > 0.0, (seed, k, between)
    assert res.violations == 0


def test_recovery_raises_the_clearance_again_after_an_obstacle_pushes_through():
    # A circle driven through link 2 at 3 m/s, faster than the arm can retreat: every
    # tick stays finite, recoveries happen, and once it has passed the clearance rises.
    sc = _upright((0.4, 0.4))
    problem = sc.problem
    motion = WorldMotion(problem.world, {
        0: ConstantVelocity(np.array([0.4, 0.4]), np.array([-3.0, 0.0]))
    })
    c = Controller(problem, rate=500.0)
    res = simulate(problem, sc.q0, c, motion=motion, duration=0.5, tolerance=1e-6)
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.qdot))
    assert res.recoveries > 0
    last = int(np.nonzero(res.recovery)[0][-1])
    assert res.clearance[last + 1:].min() > 0.0
    assert res.clearance[-1] > res.clearance[: last + 1].min()
