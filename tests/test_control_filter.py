"""The velocity-aware safety filter (control/filter.py): its rows, and what its QP keeps.

Every row the filter hands its QP is checked against finite differences of a distance
computed here by brute force (tests/brute.py), not by the library: an obstacle row
against ``d(q + eps qdot, c + eps v_obs)``, a self row against the distance of the two
links, a prediction row against the distance to the swept capsule (both its ends
translated by ``eps v_obs``). The rows are read where the filter passes them to the
solver (a spy that records the arguments and calls the real solver).
"""

from __future__ import annotations

import numpy as np
import pytest

from brute import link_sphere_distances, point_segment_distance, segment_distance, self_distances
from conftest import build_problem, fk_joints
from newtonapf.control import Controller
from newtonapf.control.filter import HARD_PENALTY, SELF_MARGIN, SOFT_PENALTY, SafetyFilter
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.kernels import qp
from newtonapf.kinematics import PlanarChain

EPS = 1e-6
GAMMA = 5.0


@pytest.fixture
def rows(monkeypatch):
    """The (a, b, mu) of every QP the filter solves, in order."""
    calls = []
    real = qp.solve

    def spy(x0, w, lo, hi, a, b, mu, lam, x, *args):
        calls.append((a.copy(), b.copy(), mu.copy()))
        return real(x0, w, lo, hi, a, b, mu, lam, x, *args)

    monkeypatch.setattr(qp, "solve", spy)
    return calls


# -- scenes: a planar chain and a spatial arm ------------------------------------------


class Planar:
    """A folded planar chain among circles, its links' segments by an independent FK."""

    def __init__(self, seed: int):
        rng = np.random.default_rng(seed)
        self.chain = chain = PlanarChain(0.2, n_links=6, link_radius=0.02)
        while True:
            q = rng.uniform(-1.6, 1.6, 6)
            q[0] = rng.uniform(-np.pi, np.pi)
            a, b = self.segments(q)
            d = _quick_self(a, b, chain.radii, chain.self_pairs)
            if d.min() > 0.03 and np.count_nonzero(d < 0.1) >= 2:
                break
        centers, radii = _near_links(rng, a, b, chain.radii, 4)
        self.q = q
        self.sc = build_problem(chain, centers, radii, chain.base + 1.0, q, rho0=0.02, rho1=0.15,
                                self_rho0=0.01, self_rho1=0.12, profile="paper_c2")
        self.problem = self.sc.problem
        self.vmax = np.ones(6)

    def segments(self, q):
        j = fk_joints(self.chain.link_lengths, self.chain.base, q)
        return j[:-1], j[1:]


class Spatial:
    """A Panda (or iiwa14) at a random configuration among spheres near its links."""

    def __init__(self, seed: int, name: str = "panda"):
        pytest.importorskip("pinocchio")
        from newtonapf.fields import (
            Barrier,
            ObstacleRepulsion,
            PositionAttraction,
            SelfCollisionRepulsion,
        )
        from newtonapf.geometry.obstacles import Spheres
        from newtonapf.geometry.proximity import World
        from newtonapf.problem import Problem
        from newtonapf.robots import load_robot

        rng = np.random.default_rng(seed)
        self.robot = robot = load_robot(name)
        while True:
            q = robot.random_configuration(rng, margin=0.1)
            a, b = self.segments(q)
            if _quick_self(a, b, robot.radii, robot.self_pairs).min() > 0.03:
                break
        centers, radii = _near_links(rng, a, b, robot.radii, 4)
        self.q = q
        world = World(robot, [Spheres(centers, radii)])
        fields = [ObstacleRepulsion(Barrier(0.02, 0.15, 1e-3, "paper_c2", "obstacles")),
                  SelfCollisionRepulsion(Barrier(0.01, 0.1, 1e-3, "paper_c2", "self_collision"))]
        self.problem = Problem(robot, world, PositionAttraction(np.array([0.4, 0.2, 0.5])),
                               fields, rho0=0.02, self_rho0=0.01)
        self.vmax = np.asarray(robot.velocity_limit, dtype=float)

    def segments(self, q):
        s = self.robot.state(q)
        return s.seg_a, s.seg_b


def _quick_self(seg_a, seg_b, radii, pairs):
    """Self distances for picking a scene (the library's closest points: setup only)."""
    i, j = pairs[:, 0], pairs[:, 1]
    _, _, p1, p2 = closest_between_segments(seg_a[i], seg_b[i], seg_a[j], seg_b[j])
    return np.linalg.norm(p1 - p2, axis=1) - radii[i] - radii[j]


def _near_links(rng, seg_a, seg_b, link_radii, count):
    """Spheres 5-100 mm beyond rho0 from random links, clear of every link."""
    dim = seg_a.shape[1]
    centers, radii = [], []
    while len(centers) < count:
        i = rng.integers(seg_a.shape[0])
        on = seg_a[i] + rng.uniform(0.1, 0.9) * (seg_b[i] - seg_a[i])
        u = rng.normal(size=dim)
        u /= np.linalg.norm(u)
        r = rng.uniform(0.03, 0.08)
        c = on + (link_radii[i] + r + 0.02 + rng.uniform(0.005, 0.1)) * u
        rho = point_segment_distance(seg_a, seg_b, c[None]) - link_radii - r
        if rho.min() > 0.025:
            centers.append(c)
            radii.append(r)
    return np.array(centers), np.array(radii)


# -- the expected rows, by finite differences of brute-force distances --------------------


def _fd_rows(dist, nq, vmax, rho0):
    """Rows [(a, b, A, Dv, h)] of the barriers on the distances ``dist(dq, s)`` (R,).

    ``dist(dq, s)``: the distances with the arm at ``q + dq`` and every obstacle
    translated by ``s v_obs``. A: dd/dq; Dv: dd/ds; each row ``A v >= -Dv - gamma h`` and
    its normalised form ``(a, b)``, ``|a vmax| = 1``. Rows whose distance no joint changes
    (|A vmax| below 1e-9: a rigid pair) are None: the filter drops them.
    """
    e = np.eye(nq) * EPS
    zero = np.zeros(nq)
    A = np.stack([(dist(e[k], 0.0) - dist(-e[k], 0.0)) / (2 * EPS) for k in range(nq)], axis=1)
    dv = (dist(zero, EPS) - dist(zero, -EPS)) / (2 * EPS)
    h = dist(zero, 0.0) - rho0
    out = []
    for r in range(h.size):
        k = float(np.linalg.norm(A[r] * vmax))
        out.append(None if k < 1e-9 else (A[r] / k, (-dv[r] - GAMMA * h[r]) / k, A[r], dv[r],
                                          h[r]))
    return out


def _expected(scene, horizon: float, forecast=None):
    """Expected hard and soft rows [(kind, pair, a, b, A, Dv, h)], in the filter's order."""
    problem = scene.problem
    q = scene.q
    ev = problem.evaluate(q)
    world = problem.world
    group = world.obstacles[0]
    centers, radii = group.centers.copy(), group.radii.copy()
    v_obs = world.obstacle_velocities.copy()
    rl = problem.robot.radii
    nq = problem.nq
    vmax = scene.vmax

    def rows_of(kind, pairs, dist, rho0):
        out = []
        if len(pairs):
            for pair, row in zip(pairs, _fd_rows(dist, nq, vmax, rho0), strict=True):
                if row is not None:
                    out.append((kind, pair, *row))
        return out

    oi, oj = ev.prox.obstacle.link, ev.prox.obstacle.obstacle

    def d_obs(dq, s):
        a, b = scene.segments(q + dq)
        return (point_segment_distance(a[oi], b[oi], centers[oj] + s * v_obs[oj])
                - rl[oi] - radii[oj])

    hard = rows_of("obstacle", list(zip(oi, oj, strict=True)), d_obs, problem.rho0)
    si, sj = ev.prox.self_contacts.link, ev.prox.self_contacts.other_link

    def d_self(dq, s):
        a, b = scene.segments(q + dq)
        return segment_distance(a[si], b[si], a[sj], b[sj]) - rl[si] - rl[sj]

    # A self pair's barrier keeps SELF_MARGIN from its zone.
    hard += rows_of("self", list(zip(si, sj, strict=True)), d_self,
                    problem.self_rho0 + SELF_MARGIN)
    soft = []
    if horizon > 0:
        reach = 0.15
        a0, b0 = scene.segments(q)
        li, oj2, c0s, c1s = [], [], [], []
        for j in range(centers.shape[0]):
            if not np.any(v_obs[j]):
                continue
            pts = (forecast or {}).get(j)
            if pts is None:
                pts = np.array([centers[j], centers[j] + v_obs[j] * horizon])
            for c0, c1 in zip(pts[:-1], pts[1:], strict=True):
                near = np.nonzero(segment_distance(a0, b0, c0, c1) - rl - radii[j] < reach)[0]
                li += list(near)
                oj2 += [j] * near.size
                c0s += [c0] * near.size
                c1s += [c1] * near.size
        li, oj2 = np.array(li, dtype=int), np.array(oj2, dtype=int)
        c0s = np.array(c0s).reshape(-1, a0.shape[1])
        c1s = np.array(c1s).reshape(-1, a0.shape[1])

        def d_sweep(dq, s):
            a, b = scene.segments(q + dq)
            shift = s * v_obs[oj2]
            return segment_distance(a[li], b[li], c0s + shift, c1s + shift) - rl[li] - radii[oj2]

        soft = rows_of("sweep", list(zip(li, oj2, strict=True)), d_sweep, problem.rho0)
    return ev, hard, soft


def _assert_rows(captured, expected, what, vmax):
    """The captured normalised rows are the expected ones.

    Compared in the rows' own units (the normalised row times the expected norm): a row
    that nearly no joint changes (two links almost rigid together) has a direction that
    finite differences cannot resolve, and a size that makes it moot.
    """
    a, b, _ = captured
    assert a.shape[0] == len(expected), (what, a.shape[0], len(expected))
    for k, (kind, pair, ea, eb, A, _dv, _h) in enumerate(expected):
        scale = float(np.linalg.norm(A) / np.linalg.norm(ea))  # the row's norm |A vmax|
        # Finite differences know that norm to about 1e-9 |vmax| (absolute).
        known = 1e-9 * float(np.linalg.norm(vmax)) / scale
        msg = f"{what} {kind} {pair}"
        np.testing.assert_allclose(a[k] * scale, A, rtol=0, atol=1e-7, err_msg=msg)
        np.testing.assert_allclose(b[k] * scale, eb * scale, rtol=1e-7 + known, atol=1e-7,
                                   err_msg=msg)


def _pairs_within_reach(scene):
    """(obstacle pairs, self pairs) within the fields' reach, by brute force."""
    problem = scene.problem
    a, b = scene.segments(scene.q)
    g = problem.world.obstacles[0]
    rho = link_sphere_distances(a, b, problem.robot.radii, g.centers, g.radii)
    srho = self_distances(a, b, problem.robot.radii, problem.world.pairs)
    return rho, srho


def _scenes():
    out = [("planar", s) for s in (1, 2, 3)]
    out += [("panda", s) for s in (4, 5)] + [("iiwa14", 6)]
    return out


def _build(kind, seed):
    return Planar(seed) if kind == "planar" else Spatial(seed, kind)


@pytest.mark.parametrize(("kind", "seed"), _scenes())
def test_hard_rows_are_the_finite_differences_of_the_distances(kind, seed, rows):
    scene = _build(kind, seed)
    problem = scene.problem
    rng = np.random.default_rng(seed + 100)
    world = problem.world
    m, dim = world.n_obstacles, problem.robot.dim
    world.update(velocities=rng.normal(size=(m, dim)) * 0.5)
    filt = SafetyFilter(problem, scene.vmax, GAMMA, horizon=0.0)
    ev, hard, soft = _expected(scene, 0.0)
    assert not soft
    # The rows cover exactly the pairs within the fields' reach (brute force), less the
    # pairs whose distance no joint changes (a link turning about its own axis).
    rho, srho = _pairs_within_reach(scene)
    c, cs = ev.prox.obstacle, ev.prox.self_contacts
    assert set(zip(c.link, c.obstacle, strict=True)) == {tuple(x) for x in np.argwhere(rho < 0.15)}
    assert ({tuple(sorted(p)) for p in zip(cs.link, cs.other_link, strict=True)}
            == {tuple(sorted(p)) for p in world.pairs[srho < 0.1]})
    assert sum(k == "obstacle" for k, *_ in hard) >= 2 and sum(k == "self" for k, *_ in hard) >= 1
    nominal = rng.uniform(-1, 1, problem.nq) * scene.vmax
    filt(ev, nominal, -scene.vmax, scene.vmax)
    assert len(rows) == 1
    a, b, mu = rows[0]
    # Normalised: |a_k * vmax| = 1; every hard row weighs the hard penalty.
    np.testing.assert_allclose(np.linalg.norm(a * scene.vmax, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(mu, HARD_PENALTY)
    _assert_rows(rows[0], hard, kind, scene.vmax)
    # Along any (qdot, v_obs): the rate of the distance is a . qdot - n . v_obs.
    for k, (_kind, _pair, _a, _b, A, _dv, h) in enumerate(hard):
        qdot = rng.normal(size=problem.nq)
        scale = np.linalg.norm(A * scene.vmax)
        rate = scale * (a[k] @ qdot - b[k]) - GAMMA * h
        known = 1e-9 * float(np.linalg.norm(scene.vmax)) / scale
        np.testing.assert_allclose(rate, A @ qdot + _dv, rtol=1e-7,
                                   atol=1e-7 + known * GAMMA * abs(h))


@pytest.mark.parametrize(("kind", "seed"), [("planar", 7), ("panda", 8)])
def _sweep_gap(scene, v, horizon, forecast=None):
    """Smallest axis distance of a link to a moving sphere's predicted path [m]."""
    a0, b0 = scene.segments(scene.q)
    centers = scene.problem.world.obstacles[0].centers
    gap = np.inf
    for j in np.nonzero(np.any(v != 0, axis=1))[0]:
        pts = (forecast or {}).get(j)
        if pts is None:
            pts = np.array([centers[j], centers[j] + v[j] * horizon])
        for c0, c1 in zip(pts[:-1], pts[1:], strict=True):
            gap = min(gap, float(segment_distance(a0, b0, c0, c1).min()))
    return gap


@pytest.mark.parametrize(("kind", "seed"), [("planar", 7), ("panda", 8)])
def test_prediction_rows_are_the_finite_differences_of_the_distance_to_the_sweep(kind, seed,
                                                                                 rows):
    scene = _build(kind, seed)
    problem = scene.problem
    world = problem.world
    rng = np.random.default_rng(seed)
    m, dim = world.n_obstacles, problem.robot.dim
    horizon = 0.5
    c = world.obstacles[0].centers[2].copy()
    bend = np.array([0.2, -0.1, 0.05][:dim])
    path = np.array([c, c + 0.1, c + bend, c + 0.3])
    # Sweeps that cross no link's axis (where the distance has no derivative; see the
    # next test), and a static sphere, which has no sweep.
    while True:
        v = rng.normal(size=(m, dim)) * 0.8
        v[0] = 0.0
        if min(_sweep_gap(scene, v, horizon), _sweep_gap(scene, v, horizon, {2: path})) > 1e-3:
            break
    world.update(velocities=v)
    filt = SafetyFilter(problem, scene.vmax, GAMMA, horizon=horizon)
    ev, hard, soft = _expected(scene, horizon)
    assert len(soft) >= 2
    filt(ev, np.zeros(problem.nq), -scene.vmax, scene.vmax)
    a, b, mu = rows[0]
    np.testing.assert_array_equal(mu[: len(hard)], HARD_PENALTY)
    np.testing.assert_array_equal(mu[len(hard):], SOFT_PENALTY)
    _assert_rows((a[: len(hard)], b[: len(hard)], None), hard, "hard", scene.vmax)
    _assert_rows((a[len(hard):], b[len(hard):], None), soft, "sweep", scene.vmax)
    # A known path (a scene's motion) replaces the straight sweep: a bent path of 3 legs.
    filt.forecast = {2: path}
    rows.clear()
    filt(ev, np.zeros(problem.nq), -scene.vmax, scene.vmax)
    _, hard, soft = _expected(scene, horizon, forecast={2: path})
    assert sum(p[1] == 2 for _k, p, *_ in soft) >= 2
    a, b, _ = rows[0]
    _assert_rows((a[len(hard):], b[len(hard):], None), soft, "path", scene.vmax)


def test_a_link_across_the_sweep_is_asked_to_leave_sideways(rows):
    # Link 2 of a bent chain, from (0, 0.25) up and to the right, lies across the path of
    # a circle coming from +x along y = 0.4: the distance to the swept capsule is 0
    # around there (no derivative). The row's normal is across the sweep's axis, on the
    # link's side: n = (0, 1), at the crossing p, with h = -(r + R + rho0).
    chain = PlanarChain(0.25, n_links=4, link_radius=0.01)
    q0 = np.array([np.pi / 2, -0.6, 0.0, 0.0])
    sc = build_problem(chain, np.array([[0.8, 0.4]]), 0.05, np.array([0.3, 0.8]), q0,
                       rho0=0.02, self_collision=False, profile="paper_c2")
    problem = sc.problem
    v = np.array([-1.0, 0.0])
    problem.world.update(velocities=v[None])
    filt = SafetyFilter(problem, np.ones(4), GAMMA, horizon=0.8)
    ev = problem.evaluate(q0)
    assert len(ev.prox.obstacle) == 0  # no hard row: the circle is still far
    filt(ev, np.zeros(4), -np.ones(4), np.ones(4))
    a, b, mu = rows[0]
    np.testing.assert_array_equal(mu, SOFT_PENALTY)
    j = fk_joints(chain.link_lengths, chain.base, q0)
    c0, c1 = np.array([0.8, 0.4]), np.array([0.0, 0.4])
    near = segment_distance(j[:-1], j[1:], c0, c1) - 0.01 - 0.05 < 0.15
    np.testing.assert_array_equal(near, [True, True, True, False])
    # Link 1's row is dropped: its closest point (0, 0.25) moves along x only, across n.
    assert a.shape[0] == 2
    t = (0.4 - j[1, 1]) / (j[2, 1] - j[1, 1])

    def point(q):  # the crossing point, carried by link 2
        jj = fk_joints(chain.link_lengths, chain.base, q)
        return jj[1] + t * (jj[2] - jj[1])

    jac = np.stack([(point(q0 + e) - point(q0 - e)) / (2 * EPS) for e in np.eye(4) * EPS],
                   axis=1)
    n = np.array([0.0, 1.0])
    A = n @ jac
    h = -(0.01 + 0.05 + 0.02)
    k = np.linalg.norm(A)
    np.testing.assert_allclose(a[0], A / k, atol=1e-7)
    np.testing.assert_allclose(b[0], (n @ v - GAMMA * h) / k, atol=1e-7)
    # Link 3 (beyond the crossing, 56 mm above the axis) has an ordinary row.

    def d3(dq, s):
        jj = fk_joints(chain.link_lengths, chain.base, q0 + dq)
        return segment_distance(jj[2:3], jj[3:4], c0 + s * v, c1 + s * v) - 0.01 - 0.05

    (ea, eb, *_), = _fd_rows(d3, 4, np.ones(4), 0.02)
    np.testing.assert_allclose(a[1], ea, atol=1e-7)
    np.testing.assert_allclose(b[1], eb, atol=1e-7)


def _feasible_tick(scene, rng):
    """Velocities small enough that every hard row can be met; a nominal that breaks some."""
    problem = scene.problem
    world = problem.world
    world.update(velocities=rng.normal(size=(world.n_obstacles, problem.robot.dim)) * 0.05)
    ev, hard, _ = _expected(scene, 0.0)
    # Full speed against the rows: the steepest descent of the clearances.
    A = np.array([r[4] for r in hard])
    nominal = -np.sign(A.sum(axis=0)) * scene.vmax
    return ev, hard, nominal


@pytest.mark.parametrize(("kind", "seed"), _scenes())
def test_the_filtered_target_keeps_every_hard_row_when_it_can(kind, seed):
    scene = _build(kind, seed)
    rng = np.random.default_rng(seed + 200)
    ev, hard, nominal = _feasible_tick(scene, rng)
    A = np.array([r[4] for r in hard])
    dv = np.array([r[5] for r in hard])
    h = np.array([r[6] for r in hard])
    # n . (J v - v_obs) >= -gamma h, in the rows' own units [m/s].
    assert np.any(A @ nominal + dv < -GAMMA * h - 1e-3), "the nominal breaks no row"
    filt = SafetyFilter(scene.problem, scene.vmax, GAMMA, horizon=0.0)
    out = filt(ev, nominal, -scene.vmax, scene.vmax)
    assert not out.infeasible and out.violation <= 1e-9
    assert out.hard_rows == len(hard)
    x = out.target
    assert np.all(np.abs(x) <= scene.vmax)
    slack = A @ x + dv + GAMMA * h
    assert slack.min() >= -1e-7, slack.min()
    assert slack.min() <= 1e-6  # some row binds: the filter moved the target
    # And it is the nearest such target: moving toward the nominal breaks a row.
    step = x + 1e-3 * (nominal - x)
    assert np.min(A @ step + dv + GAMMA * h) < 0.0


def _upright(center, speed):
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    sc = build_problem(chain, np.array([center]), 0.05, np.array([0.3, 0.8]), q0, rho0=0.02,
                       self_collision=False, profile="paper_c2")
    sc.problem.world.update(velocities=np.array([speed], dtype=float))
    return sc


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])
def test_an_infeasible_tick_is_counted_and_its_command_sent(fused):
    # A circle 30 mm from link 2 coming in at 3 m/s: no joint velocity within 1 rad/s
    # opens the clearance that fast (link 2 moves at most 0.5 m/s), so the hard row
    # cannot be met. The least-violating target is sent: away from the circle.
    sc = _upright((0.05 + 0.02 + 0.03, 0.4), (-3.0, 0.0))
    c = Controller(sc.problem, rate=1000.0, fused=fused)
    assert (c.fused is not None) is fused
    qd = c.step(sc.q0)
    assert c.infeasible_ticks == 1
    assert np.all(np.isfinite(qd)) and np.any(qd != 0.0)
    assert np.all(np.isfinite(c.last.target)) and np.max(np.abs(c.last.target)) > 0.5
    # Link 2 (on x = 0, y in [0.25, 0.5]) is sent away from the circle, to -x.
    jac = sc.problem.evaluate(sc.q0).state.point_jacobians(np.array([1]),
                                                           np.array([[0.0, 0.4]]))[0]
    assert (jac @ c.last.target)[0] < 0.0
    # Slow enough, the same tick is feasible and not counted.
    sc = _upright((0.05 + 0.02 + 0.03, 0.4), (-0.05, 0.0))
    c = Controller(sc.problem, rate=1000.0, fused=fused)
    c.step(sc.q0)
    assert c.infeasible_ticks == 0


def _assert_opened(problem, q0, rate, fused):
    """The first tick opens the self pair nearest its zone at gamma (SELF_MARGIN - h)."""
    ev = problem.evaluate(q0)
    s = ev.prox.self_contacts
    k = int(np.argmin(s.rho))
    h = float(s.rho[k] - problem.self_rho0)
    assert 0.0 < h < SELF_MARGIN
    jac = (ev.state.point_jacobians(s.link[k:k + 1], s.point[k:k + 1])
           - ev.state.point_jacobians(s.other_link[k:k + 1], s.other_point[k:k + 1]))
    row = np.einsum("mk,mkn->mn", s.normal[k:k + 1], jac)[0]  # distance rate per qdot
    need = GAMMA * (SELF_MARGIN - h)
    rates = {}
    for filt in ("none", "barrier"):
        c = Controller(problem, rate=rate, filter=filt, fused=fused, gain=GAMMA)
        assert (c.fused is not None) is fused
        c.step(q0)
        rates[filt] = float(row @ c.last.target)
    assert rates["none"] < need - 1e-3, rates  # the law alone opens it too slowly
    np.testing.assert_allclose(rates["barrier"], need, rtol=1e-6)
    return s.link[k], s.other_link[k]


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])
def test_a_self_pair_inside_its_margin_is_opened_at_gamma_times_its_depth(fused):
    # A 4-link chain folded back on itself: links 0 and 2 are 4 mm from their zone,
    # inside SELF_MARGIN. The law alone (filter "none": the self repulsion) opens the
    # pair at about 10 mm/s; the filter asks for gamma (SELF_MARGIN - h) = 20 mm/s, so
    # the check can prove full-speed tracks again (docs/control.md).
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 3.0856, 0.0, 0.0])
    sc = build_problem(chain, np.array([[2.0, 2.0]]), 0.05, np.array([0.3, -0.3]), q0,
                       rho0=0.02, self_rho0=0.01, self_rho1=0.06, profile="paper_c2")
    pair = _assert_opened(sc.problem, q0, 1000.0, fused)
    assert {int(pair[0]), int(pair[1])} == {0, 2}


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])
def test_a_panda_self_pair_inside_its_margin_is_opened_too(fused):
    # The Panda's links 4 and 8 (capsules of panda_link3 and panda_link5) about 5 mm
    # from their zone; the law alone opens them at 5 mm/s, the filter at 14 mm/s.
    pytest.importorskip("pinocchio")
    from newtonapf.scene import load_scene

    scene = load_scene("scenes/panda_crossing.toml")
    q0 = np.array([0.3504, -0.7459, -0.5047, -0.6158, 0.7331, 3.5525, -0.7567])
    _assert_opened(scene.problem, q0, 100.0, fused)
