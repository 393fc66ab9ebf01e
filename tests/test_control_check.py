"""The continuous check of a tick's track (control/check.py ``TrackChecker``).

Soundness is checked against dense sampling of the track, with every distance computed
here by brute force (tests/brute.py) and the chain's positions by an independent FK: an
accepted track keeps every static and self pair outside its forbidden zone to rest,
every moving pair during the tick (with the obstacles where they are at each instant),
and every joint inside its room.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from brute import point_segment_distance, segment_distance, self_distances
from conftest import build_problem, fk_path
from newtonapf.control.check import TrackChecker, joint_room
from newtonapf.kernels import otg
from newtonapf.kinematics import PlanarChain

POLE = 0.05  # the joint-limit barrier's pole [rad]
LIMIT = 2.6  # joint limits +-LIMIT [rad]


def _track(q, qd, qdd, target, amax, jmax, dt):
    n = q.size
    track = np.zeros((n, otg.TRACK_ROWS, 5))
    nseg = np.zeros(n, dtype=np.int64)
    p1, v1, a1 = np.empty(n), np.empty(n), np.empty(n)
    rest = otg.build_track(q, qd, qdd, target, amax, jmax, dt, track, nseg, p1, v1, a1)
    return track, nseg, rest


def _draw(seed: int):
    """A chain near circles (some moving), a moving start state and a target."""
    rng = np.random.default_rng(seed)
    chain = PlanarChain(0.25, n_links=4, link_radius=0.01, lower=np.full(4, -LIMIT),
                        upper=np.full(4, LIMIT))
    while True:
        q = rng.uniform(-1.8, 1.8, 4)
        q[0] = rng.uniform(-LIMIT + POLE, LIMIT - POLE)
        if rng.random() < 0.3:  # a joint close to its limit's pole
            k = rng.integers(4)
            q[k] = np.sign(rng.normal()) * (LIMIT - POLE - rng.uniform(0.001, 0.1))
        j = fk_path(chain.link_lengths, chain.base, q[None])[0]
        if self_distances(j[:-1], j[1:], chain.radii, chain.self_pairs).min() > 0.02:
            break
    centers, radii = [], []
    while len(centers) < 3:
        i = rng.integers(4)
        on = j[i] + rng.uniform(0.2, 1.0) * (j[i + 1] - j[i])
        ang = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(0.02, 0.08)
        c = on + (0.01 + r + 0.02 + rng.uniform(0.002, 0.08)) * np.array([np.cos(ang),
                                                                           np.sin(ang)])
        if point_segment_distance(j[:-1], j[1:], c[None]).min() - 0.01 - r > 0.021:
            centers.append(c)
            radii.append(r)
    sc = build_problem(chain, np.array(centers), np.array(radii), np.array([0.5, 0.5]), q,
                       rho0=0.02, self_rho0=0.01, limits=(POLE, 0.3), profile="paper_c2")
    v = rng.normal(size=(3, 2)) * rng.uniform(0.0, 2.0)
    v[rng.random(3) < 0.4] = 0.0
    sc.problem.world.update(velocities=v)
    amax = np.full(4, rng.choice([1.0, 3.0, 10.0]))
    jmax = np.full(4, rng.choice([500.0, 5000.0]))
    qd = rng.uniform(-1, 1, 4) * rng.choice([0.3, 1.0])
    qdd = rng.uniform(-1, 1, 4) * amax * rng.choice([0.0, 1.0])
    target = rng.uniform(-1, 1, 4)
    dt = float(rng.choice([1e-3, 1e-2]))
    return sc, chain, (q, qd, qdd, target, amax, jmax, dt)


def _clear_along(sc, chain, track, nseg, rest, dt, v, p0):
    """Brute-force minimum clearances along the densely sampled track.

    Returns (static, moving, self, joint) margins: the smallest ``rho - rho0`` over static
    obstacles to rest, over moving ones during the tick (obstacles where they are at each
    instant), over self pairs to rest, and the joints' distance into their room [rad].
    """
    ts = np.unique(np.concatenate((np.linspace(0.0, dt, 50), np.linspace(dt, rest, 300))))
    qs = np.empty((ts.size, 4))
    q = np.empty(4)
    for k, t in enumerate(ts):
        otg.sample(track, nseg, t, q)
        qs[k] = q
    j = fk_path(chain.link_lengths, chain.base, qs)
    g = sc.problem.world.obstacles[0]
    moving = np.any(v != 0.0, axis=1)
    pos = p0[None] + np.minimum(ts, dt)[:, None, None] * v[None]  # (T, M, 2)
    rho = (point_segment_distance(j[:, :-1, None], j[:, 1:, None], pos[:, None])
           - chain.radii[None, :, None] - g.radii[None, None, :] - 0.02)  # (T, L, M)
    static_m = float(rho[:, :, ~moving].min()) if (~moving).any() else np.inf
    moving_m = float(rho[ts <= dt][:, :, moving].min()) if moving.any() else np.inf
    pairs = sc.problem.world.pairs
    i1, i2 = pairs[:, 0], pairs[:, 1]
    d = segment_distance(j[:, i1], j[:, i1 + 1], j[:, i2], j[:, i2 + 1], iterations=40)
    self_m = float((d - chain.radii[i1] - chain.radii[i2] - 0.01).min())
    room = np.minimum(qs - (-LIMIT + POLE), (LIMIT - POLE) - qs)
    return static_m, moving_m, self_m, float(room.min())


def _check(sc, state, max_evals=12):
    q, qd, qdd, target, amax, jmax, dt = state
    problem = sc.problem
    ev = problem.evaluate(q)
    track, nseg, rest = _track(q, qd, qdd, target, amax, jmax, dt)
    v = problem.world.obstacle_velocities.copy()
    speeds = np.linalg.norm(v, axis=1)
    p0 = problem.world.obstacle_positions().copy()
    res = TrackChecker(problem).check(ev, track, nseg, dt, rest, speeds > 0, speeds, max_evals)
    # The check leaves the world where it found it.
    np.testing.assert_array_equal(problem.world.obstacle_positions(), p0)
    return res, track, nseg, rest, v, p0


def _sound(seed):
    sc, chain, state = _draw(seed)
    if not sc.problem.evaluate(state[0]).clearance.safe:
        return None
    res, track, nseg, rest, v, p0 = _check(sc, state)
    if res.safe:
        margins = _clear_along(sc, chain, track, nseg, rest, state[-1], v, p0)
        assert min(margins) > 0.0, (seed, margins)
    return res


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1))
def test_an_accepted_track_is_clear_under_dense_sampling(seed):
    _sound(seed)


def test_the_draws_exercise_both_verdicts_and_every_blocker():
    # So that the property above is not vacuous: the same draws are accepted and
    # refused, for each reason.
    verdicts = [r for r in (_sound(s) for s in range(60)) if r is not None]
    accepted = sum(r.safe for r in verdicts)
    assert accepted >= 15 and len(verdicts) - accepted >= 15, (accepted, len(verdicts))
    blockers = {r.blocker for r in verdicts if not r.safe}
    assert {"obstacle", "moving", "joint_limit"} <= blockers, blockers


# -- the braking rule, one track at a time ------------------------------------------------


def _stretched(gap, circle_radius=0.05):
    """A stretched chain along +x (tip at (1, 0)), a circle above the tip ``gap`` beyond rho0."""
    chain = PlanarChain(0.25, n_links=4, link_radius=0.01)
    q0 = np.zeros(4)
    c = np.array([1.0, 0.01 + circle_radius + 0.02 + gap])
    sc = build_problem(chain, c[None], circle_radius, np.array([0.0, 1.0]), q0, rho0=0.02,
                       self_collision=False, profile="paper_c2")
    return sc


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_full_speed_toward_a_wall_with_no_room_to_brake_is_refused(dt):
    # Joint 1 turns at 1 rad/s toward the circle: the tip (1 m out) comes up at 1 m/s.
    # The tick moves it 1 mm (10 mm at 100 Hz), but braking from 1 rad/s at 10 rad/s^2
    # takes 0.05 rad: 50 mm at the tip, more than the 20 mm of clearance.
    amax, jmax = np.full(4, 10.0), np.full(4, 5000.0)
    qd = np.array([1.0, 0.0, 0.0, 0.0])
    for gap, speed, safe in ((0.02, 1.0, False), (0.08, 1.0, True), (0.02, -1.0, True),
                             (0.02, 0.3, True)):
        sc = _stretched(gap)
        problem = sc.problem
        ev = problem.evaluate(sc.q0)
        track, nseg, rest = _track(sc.q0, qd * speed, np.zeros(4), qd * speed, amax, jmax, dt)
        # The tick alone is clear: the end of the tick is well outside rho0.
        q1 = np.empty(4)
        otg.sample(track, nseg, dt, q1)
        assert problem.evaluate(q1).clearance.minimum > 0.005
        res = TrackChecker(problem).check(ev, track, nseg, dt, rest, np.zeros(1, bool),
                                          np.zeros(1), 12)
        assert res.safe == safe, (gap, speed, res)
        if not safe:
            assert res.blocker == "obstacle"
        # Brute force agrees: the braking does (or does not) reach rho0.
        ts = np.linspace(0.0, rest, 400)
        qs = np.empty((ts.size, 4))
        for k, t in enumerate(ts):
            otg.sample(track, nseg, t, qs[k])
        j = fk_path(sc.chain.link_lengths, sc.chain.base, qs)
        rho = point_segment_distance(j[:, :-1], j[:, 1:], sc.world.obstacles[0].centers[0])
        assert (rho.min() - 0.01 - 0.05 - 0.02 > 0) == safe


def test_a_moving_obstacle_counts_only_during_the_tick():
    # The same braking toward the circle is refused while the circle is static, but a
    # circle that moves is checked over the tick only (docs/control.md): among moving
    # obstacles stopping is not always safe, the filter decides.
    dt = 1e-3
    amax, jmax = np.full(4, 10.0), np.full(4, 5000.0)
    qd = np.array([1.0, 0.0, 0.0, 0.0])
    sc = _stretched(0.02)
    problem = sc.problem
    track, nseg, rest = _track(sc.q0, qd, np.zeros(4), qd, amax, jmax, dt)
    check = TrackChecker(problem)
    ev = problem.evaluate(sc.q0)
    for vy, safe in ((-0.01, True), (-25.0, False)):
        problem.world.update(velocities=np.array([[0.0, vy]]))
        res = check.check(ev, track, nseg, dt, rest, np.ones(1, bool), np.array([abs(vy)]), 12)
        assert res.safe == safe
    # Fast enough to close the 20 mm within the tick, it is refused, as "moving".
    assert res.blocker == "moving"


# -- the self pairs' relative bound ---------------------------------------------------------


def _relative_fd(robot, segments, q, pairs, eps=1e-6):
    """(nq, P) |d d_p / d q_k| by central differences of brute-force self distances."""
    out = np.empty((q.size, pairs.shape[0]))
    i, j = pairs[:, 0], pairs[:, 1]
    for k in range(q.size):
        e = np.zeros(q.size)
        e[k] = eps
        a, b = segments(q + e)
        dp = segment_distance(a[i], b[i], a[j], b[j])
        a, b = segments(q - e)
        dm = segment_distance(a[i], b[i], a[j], b[j])
        out[k] = np.abs(dp - dm) / (2 * eps)
    return out


def _robots():
    chain = PlanarChain(0.25, n_links=6, link_radius=0.01)

    def chain_segments(q):
        jj = fk_path(chain.link_lengths, chain.base, q[None])[0]
        return jj[:-1], jj[1:]

    out = [("chain", chain, chain_segments)]
    try:
        from newtonapf.robots import load_robot
    except ImportError:  # pragma: no cover
        return out
    for name in ("panda", "iiwa14"):
        try:
            robot = load_robot(name)
        except Exception:  # pragma: no cover - without pinocchio
            continue

        def segments(q, robot=robot):
            s = robot.state(q)
            return s.seg_a, s.seg_b

        out.append((name, robot, segments))
    return out


@pytest.mark.parametrize("which", ["chain", "panda", "iiwa14"])
def test_the_self_pairs_relative_bound_holds_and_ignores_rigid_joints(which):
    found = {name: (robot, seg) for name, robot, seg in _robots()}
    if which not in found:
        pytest.importorskip("pinocchio")
    robot, segments = found[which]
    sc = build_problem(robot, np.array([[9.0] * robot.dim]), 0.1,
                       np.full(robot.dim, 0.3), np.zeros(robot.nq)) if which == "chain" else None
    problem = sc.problem if sc is not None else _spatial_problem(robot)
    rel = TrackChecker(problem).relative
    pairs = problem.world.pairs
    assert rel.shape == (robot.nq, pairs.shape[0])
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(8):
        if which == "chain":
            q = rng.uniform(-2.0, 2.0, robot.nq)
        else:
            q = robot.random_configuration(rng, margin=0.05)
        fd = _relative_fd(robot, segments, q, pairs)
        # The bound holds: no joint changes a pair's distance faster than rel[k, p].
        assert np.all(fd <= rel + 1e-6), np.max(fd - rel)
        # A joint that moves both links (or neither) of a pair changes nothing: its bound
        # is 0, and its rate is 0 too.
        assert np.all(fd[rel == 0.0] < 1e-6)
        worst = max(worst, float(np.max(fd / np.where(rel > 0, rel, np.inf))))
    # And it is not vacuous: some joint comes within a factor 3 of its bound.
    assert worst > 1 / 3
    # The joints of the chain's pair (i, j), i < j: exactly those between them move it.
    if which == "chain":
        for p, (i, j) in enumerate(pairs):
            np.testing.assert_array_equal(rel[:, p] > 0, (np.arange(robot.nq) > i)
                                          & (np.arange(robot.nq) <= j))


def _spatial_problem(robot):
    from newtonapf.fields import Barrier, ObstacleRepulsion, PositionAttraction
    from newtonapf.geometry.obstacles import Spheres
    from newtonapf.geometry.proximity import World
    from newtonapf.problem import Problem

    world = World(robot, [Spheres(np.array([[5.0, 5.0, 5.0]]), 0.1)])
    return Problem(robot, world, PositionAttraction(np.array([0.4, 0.2, 0.5])),
                   [ObstacleRepulsion(Barrier(0.02, 0.1, 1e-3, "paper_c2", "obstacles"))],
                   rho0=0.02)


def test_joint_room_is_inside_the_pole():
    chain = PlanarChain(0.25, n_links=4, lower=np.full(4, -LIMIT), upper=np.full(4, LIMIT))
    sc = build_problem(chain, np.array([[9.0, 9.0]]), 0.1, np.array([0.3, 0.3]), np.zeros(4),
                       limits=(POLE, 0.3))
    lo, hi = joint_room(sc.problem)
    assert np.all(lo > -LIMIT + POLE) and np.all(lo < -LIMIT + POLE + 1e-9)
    assert np.all(hi < LIMIT - POLE) and np.all(hi > LIMIT - POLE - 1e-9)
    sc = build_problem(chain, np.array([[9.0, 9.0]]), 0.1, np.array([0.3, 0.3]), np.zeros(4))
    lo, hi = joint_room(sc.problem)
    np.testing.assert_array_equal(lo, -LIMIT)
    np.testing.assert_array_equal(hi, LIMIT)
