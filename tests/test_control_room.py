"""Two rules of the tick's cut-back: each joint's room, and braking that cannot be proved.

- A joint whose track would leave its room (one tick toward the target, then braking
  to rest) has its own target cut back, by bisection, so that one joint near its limit
  does not make every cut of the whole command fail and the arm stop
  (:func:`newtonapf.kernels.otg.within_room`).
- When no cut is proved safe and braking runs out of its query budget while an obstacle
  is moving, the tick evades instead of braking in the obstacle's way; among static
  obstacles it still brakes.

Both rules run in the Python tick and in the compiled one.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import build_problem
from newtonapf.control import Controller
from newtonapf.kernels import otg
from newtonapf.kinematics import PlanarChain

R, RHO0 = 0.05, 0.02  # the circles' radius and the forbidden distance [m]
TICKS = pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])


def _extent(p, v, a, vt, amax, jmax, dt):
    """(lo, hi) of one joint's track toward ``vt`` (one tick, then braking) [rad]."""
    track = np.zeros((1, otg.TRACK_ROWS, 5))
    nseg = np.zeros(1, dtype=np.int64)
    p1, v1, a1 = np.empty(1), np.empty(1), np.empty(1)
    otg.build_track(np.array([p]), np.array([v]), np.array([a]), np.array([vt]),
                    np.array([amax]), np.array([jmax]), dt, track, nseg, p1, v1, a1)
    lo, hi = np.empty(1), np.empty(1)
    otg.extent(track, nseg, lo, hi)
    return lo[0], hi[0]


def test_within_room_keeps_each_track_in_its_room_and_cuts_no_more_than_needed():
    rng = np.random.default_rng(20261220)
    n, dt = 6, 0.01
    cut_seen = kept_seen = 0
    for _ in range(150):
        amax = rng.uniform(2.0, 20.0, n)
        jmax = amax * rng.uniform(50.0, 1000.0, n)
        lo, hi = -np.ones(n), np.ones(n)
        # near one limit (1e-6 to 0.3 rad from it), mostly heading for it
        side = rng.choice([-1.0, 1.0], n)
        p = side * (1.0 - 10.0 ** rng.uniform(-6.0, np.log10(0.3), n))
        v = side * rng.uniform(-0.3, 0.3, n) * rng.integers(0, 2, n)
        a = np.zeros(n)
        vt = side * rng.uniform(-0.5, 2.0, n)
        out = np.empty(n)
        cut = otg.within_room(p, v, a, vt, amax, jmax, dt, lo, hi, out)
        changed = 0
        for i in range(n):
            e_lo, e_hi = _extent(p[i], v[i], a[i], vt[i], amax[i], jmax[i], dt)
            fits = e_lo >= lo[i] and e_hi <= hi[i]
            if fits:  # a joint whose track fits keeps its target exactly
                assert out[i] == vt[i]
                kept_seen += 1
                continue
            changed += 1
            b_lo, b_hi = _extent(p[i], v[i], a[i], 0.0, amax[i], jmax[i], dt)
            if b_lo < lo[i] or b_hi > hi[i]:  # even braking now leaves: no target helps
                assert out[i] == 0.0
                continue
            cut_seen += 1
            assert 0.0 <= out[i] / vt[i] < 1.0  # the same direction, cut back
            o_lo, o_hi = _extent(p[i], v[i], a[i], out[i], amax[i], jmax[i], dt)
            assert o_lo >= lo[i] and o_hi <= hi[i]
            # and no more than needed: 1e-5 of the target more leaves the room
            more = out[i] + 1e-5 * vt[i]
            m_lo, m_hi = _extent(p[i], v[i], a[i], more, amax[i], jmax[i], dt)
            assert m_lo < lo[i] or m_hi > hi[i]
        assert cut == changed
    assert cut_seen > 20 and kept_seen > 100


def _at_limit():
    """A 4-link chain with joint 3 1e-4 rad below its upper limit, pulled further up."""
    upper = np.array([2.0, 2.0, 0.3, 2.0])
    chain = PlanarChain(0.25, n_links=4, lower=np.full(4, -2.0), upper=upper)
    q0 = np.array([np.pi / 2, 0.0, upper[2] - 1e-4, 0.0])
    with pytest.warns(UserWarning, match="JointLimitRepulsion"):
        sc = build_problem(chain, np.array([[3.0, 3.0]]), R, np.array([-0.6, 0.6]), q0,
                           rho0=RHO0, self_collision=False, profile="paper_c2")
    return sc, upper


@TICKS
def test_a_joint_at_its_limit_does_not_stop_the_others(fused):
    # The goal pulls joint 3 up, into a limit 1e-4 rad away. Its speed is within what it
    # can brake from, but the tick that reaches that speed would carry it past the
    # limit; cutting the whole command by 1/2 and 1/4 would not fit either, and the arm
    # would stop. With the joint's own target cut back, the tick is taken, the other
    # joints move at their full target, and joint 3 stays within its limit.
    sc, upper = _at_limit()
    c = Controller(sc.problem, fused=fused, rate=1000.0)
    assert (c.fused is not None) is fused
    q = sc.q0.copy()
    c.step(q)
    assert c.last.kind == "nominal", c.last.kind
    assert c.last.target[2] > 0.0  # still toward the limit, as far as it may go
    assert np.max(np.abs(c.last.target[[0, 1, 3]])) > 0.1
    for _ in range(200):
        c.step(q)
        q = c.command.q.copy()
        assert q[2] <= upper[2]
    assert c.safe_stops == 0
    assert np.linalg.norm(q - sc.q0) > 0.1


def _moving_arm(velocity):
    """A 4-link chain turning fast toward a circle 10 mm beyond rho0 moving at ``velocity``."""
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    sc = build_problem(chain, np.array([[R + RHO0 + 0.01, 0.5]]), R, np.array([0.3, 0.8]),
                       q0, rho0=RHO0, self_collision=False, profile="paper_c2")
    sc.problem.world.update(velocities=np.array([velocity], dtype=float))
    return sc


@TICKS
def test_braking_unproved_among_moving_obstacles_evades_and_among_static_ones_brakes(fused):
    # The chain swings toward the circle at 2 rad/s. With no distance query allowed
    # (max_evals = 0), no track beyond its bound can be proved, braking included: with
    # the circle coming in at 10 m/s (10 mm in the 1 ms tick, all of its clearance) the
    # tick evades, at full speed; with the same circle standing still, it brakes.
    qdot = np.array([-2.0, 0.0, 0.0, 0.0])
    for velocity, kind in (((-10.0, 0.0), "evade"), ((0.0, 0.0), "safe_stop")):
        sc = _moving_arm(velocity)
        c = Controller(sc.problem, fused=fused, rate=1000.0, max_evals=0)
        c.reset(sc.q0, qdot)
        c.step(sc.q0, qdot)
        assert c.last.kind == kind, (velocity, c.last.kind)
        if kind == "evade":
            assert c.evasions == 1 and c.safe_stops == 0
            assert np.max(np.abs(c.last.target) / c.limits.velocity) == pytest.approx(1.0)
        else:
            assert c.safe_stops == 1 and c.evasions == 0
            np.testing.assert_array_equal(c.last.target, 0.0)
