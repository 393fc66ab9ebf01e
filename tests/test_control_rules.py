"""The controller's rules through ``Controller.step`` and ``simulate`` (issues 14 and 15).

Each test names one rule and fails when that rule is deleted or its sign flipped: the
obstacles' motion in the tick's own check, the evade path, the Euclidean travel bound,
the cut-back limit, the retreat from joint limits, the violation count, the latency
percentiles, the goal's honesty, the clearance record among moving obstacles, looping
paths, the limits on every path, the braking rule and the safe stop's profile.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from brute import link_sphere_distances
from conftest import build_problem, fk_joints, fk_path
from newtonapf.control import Controller, VelocityStep
from newtonapf.control import controller as controller_module
from newtonapf.control.motion import ConstantVelocity, PathMotion, WorldMotion
from newtonapf.control.simulate import SimulationResult, simulate, simulation_summary
from newtonapf.kernels import otg
from newtonapf.kernels import tick_common as tc
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import load_scene

R, RHO0 = 0.05, 0.02  # the circles' radius and the forbidden distance [m]

TICKS = pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])
"""The rules through both ticks: the compiled one (the default) and the Python one."""


def _controller(problem, fused, **kw):
    """A controller running the fused or the Python tick, and saying which it runs."""
    c = Controller(problem, fused=fused, **kw)
    assert (c.fused is not None) is fused
    return c


def _upright(center, velocity=(0.0, 0.0), **kw):
    """A 4-link chain standing up (links on x = 0), one circle with a velocity."""
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    sc = build_problem(chain, np.array([center], dtype=float), R, np.array([0.3, 0.8]), q0,
                       rho0=RHO0, self_collision=False, profile="paper_c2", **kw)
    sc.problem.world.update(velocities=np.array([velocity], dtype=float))
    return sc


def _within_limits(ctl, res, ticks):
    """|dv| <= a dt, |da| <= j dt, |v| <= vmax, |a| <= amax on the given ticks."""
    lim, dt = ctl.limits, ctl.dt
    ticks = np.asarray(ticks, dtype=int)
    assert ticks.size
    dv = res.qd_cmd[ticks + 1] - res.qd_cmd[ticks]
    da = res.qdd_cmd[ticks + 1] - res.qdd_cmd[ticks]
    assert np.all(np.abs(dv) <= lim.acceleration * dt * (1 + 1e-9)), np.max(np.abs(dv) / dt)
    assert np.all(np.abs(da) <= lim.jerk * dt * (1 + 1e-9)), np.max(np.abs(da) / dt)
    assert np.all(np.abs(res.qd_cmd[ticks + 1]) <= lim.velocity * (1 + 1e-12))
    assert np.all(np.abs(res.qdd_cmd[ticks + 1]) <= lim.acceleration * (1 + 1e-12))


# -- moving obstacles in the tick's own check -----------------------------------------------


@TICKS
def test_an_obstacle_arriving_within_the_tick_makes_the_controller_evade(fused):
    # Link 2 lies on x = 0; the circle's surface is 5 mm outside rho0 and comes in at
    # 10 m/s: within the 1 ms tick it travels 10 mm, through the forbidden zone. At
    # 1 m/s it travels 1 mm, and the same tick is taken.
    fast = _upright((R + RHO0 + 0.005, 0.4), (-10.0, 0.0))
    c = _controller(fast.problem, fused, rate=1000.0)
    qd = c.step(fast.q0)
    assert c.last.kind == "evade" and c.evasions == 1 and c.safe_stops == 0
    # The evade commands motion (through the generator, from rest: a dt per tick), away
    # from the circle: link 2 moves to -x.
    assert np.all(np.isfinite(qd)) and np.max(np.abs(qd)) > 0.0
    assert np.max(np.abs(c.last.target) / c.limits.velocity) == pytest.approx(1.0)
    jac = fast.problem.evaluate(fast.q0).state.point_jacobians(np.array([1]),
                                                               np.array([[0.0, 0.4]]))[0]
    assert (jac @ c.last.target)[0] < 0.0
    slow = _upright((R + RHO0 + 0.005, 0.4), (-1.0, 0.0))
    c = _controller(slow.problem, fused, rate=1000.0)
    c.step(slow.q0)
    assert c.last.kind == "nominal" and c.evasions == 0


@TICKS
def test_the_travel_bound_of_a_diagonal_obstacle_is_its_euclidean_speed(fused):
    # The circle comes at the tip (0, 1) along the diagonal, 12 mm beyond rho0. At
    # (-10, -10) m/s it closes 14.1 mm in the 1 ms tick: the tick must be refused,
    # although its largest component (10 mm per tick) would fit. At (-8, -8) m/s
    # (11.3 mm) the tick is clear and taken.
    u = np.array([1.0, 1.0]) / np.sqrt(2.0)
    center = np.array([0.0, 1.0]) + (R + RHO0 + 0.012) * u
    for v, kind in ((10.0, "evade"), (8.0, "nominal")):
        sc = _upright(center, (-v, -v))
        c = _controller(sc.problem, fused, rate=1000.0)
        c.step(sc.q0)
        assert c.last.kind == kind, (v, c.last)


# -- the cut-back limit ---------------------------------------------------------------------


def test_with_no_halving_allowed_the_full_step_is_still_tried(monkeypatch):
    scene = load_scene("scenes/paper_test2.toml")
    problem, q0 = scene.problem, scene.q0
    # The legacy law: VelocityStep(max_cuts=0) still tries the step itself.
    c = Controller(problem, rate=100.0, law="legacy")
    assert isinstance(c.policy, VelocityStep)
    c.policy.max_cuts = 0
    qd = c.step(q0)
    assert c.last.kind == "nominal" and c.last.cuts == 0
    assert np.max(np.abs(qd) / c.limits.velocity) == pytest.approx(1.0)
    # The tracking law: the first cut is the whole target, and with no other allowed the
    # whole target is still taken (the Python tick reads the module's CUTS).
    assert controller_module.CUTS[0] == 1.0
    monkeypatch.setattr(controller_module, "CUTS", (1.0,))
    c = _controller(problem, False, rate=100.0, filter="none")
    c.step(q0)
    assert c.last.kind == "nominal" and c.last.cuts == 0
    d_target = c.last.target
    monkeypatch.undo()
    ref = _controller(problem, False, rate=100.0, filter="none")
    ref.step(q0)
    np.testing.assert_array_equal(d_target, ref.last.target)
    # The fused tick's cuts are the same (compiled in: they cannot be patched), so its
    # first check is of the whole target too, and it takes the same target.
    assert tc.CUTS == controller_module.CUTS
    f = _controller(problem, True, rate=100.0, filter="none")
    f.step(q0)
    assert f.last.kind == "nominal" and f.last.cuts == 0
    np.testing.assert_allclose(f.last.target, ref.last.target, rtol=0, atol=1e-12)


def test_a_refused_target_is_cut_back_within_the_limits(wall):
    # At the wall (below), some ticks are refused at full target and taken at a smaller
    # scale of it: within the limits like any other.
    sc, ctl, res = wall
    cut = [k for k, kind in enumerate(res.kinds) if kind == "cut"]
    assert cut
    _within_limits(ctl, res, cut)


# -- joint limits ---------------------------------------------------------------------------


@TICKS
@pytest.mark.parametrize("side", [+1, -1])
def test_the_retreat_from_a_joint_limit_goes_inward(side, fused):
    # Joint 3 starts inside the joint-limit barrier's pole (0.05 rad from its limit): the
    # tick recovers, and its target and command turn the joint back inside.
    chain = PlanarChain(0.25, n_links=4, lower=np.full(4, -2.0), upper=np.full(4, 2.0))
    q0 = np.array([np.pi / 2, 0.3, side * (2.0 - 0.02), -0.3])
    sc = build_problem(chain, np.array([[3.0, 3.0]]), R, np.array([0.3, 0.8]), q0,
                       rho0=RHO0, self_collision=False, limits=(0.05, 0.3), profile="paper_c2")
    c = _controller(sc.problem, fused, rate=1000.0)
    qd = c.step(q0)
    assert c.last.kind == "recovery"
    assert -side * c.last.target[2] > 0.0
    np.testing.assert_array_equal(c.last.target[[0, 1, 3]], 0.0)  # nothing else is violated
    assert -side * qd[2] > 0.0
    q = c.command.q.copy()
    for _ in range(300):
        c.step(q)
        q = c.command.q.copy()
        if c.last.kind != "recovery":
            break
    assert abs(q[2]) < 2.0 - 0.05


# -- the summary's counts --------------------------------------------------------------------


def _result(clearance, latency=None, at_goal=None, **kw):
    n = len(clearance)
    latency = np.full(n - 1, 1e-4) if latency is None else np.asarray(latency)
    return SimulationResult(
        reason="duration", converged=False, t=np.arange(n) * 0.01, q=np.zeros((n, 2)),
        clearance=np.asarray(clearance, dtype=float), self_clearance=np.full(n, np.inf),
        error=np.ones(n), orientation_error=np.zeros(n), qdot=np.zeros((n - 1, 2)),
        latency=latency, recovery=np.zeros(n - 1, bool), time_to_goal=None, rate=100.0,
        has_orientation=False, at_goal=at_goal, **kw)


def test_a_tick_at_clearance_exactly_zero_is_a_violation():
    res = _result([0.1, 0.0, 0.05, 1e-12, -0.01])
    assert res.violations == 2
    assert simulation_summary(res)["violations"] == 2
    assert _result([0.1, 1e-300, 0.05]).violations == 0


def test_latency_percentiles_are_the_p50_and_p99_of_the_ticks():
    # 101 ticks of 1..101 us, shuffled: p50 = 51 us, p99 = 100 us (linear interpolation
    # between order statistics: rank 0.99 * 100 = 99), max = 101 us.
    lat = np.random.default_rng(0).permutation(np.arange(1, 102)) * 1e-6
    s = simulation_summary(_result(np.ones(102), latency=lat))
    assert s["latency_us"]["p50"] == pytest.approx(51.0, abs=1e-9)
    assert s["latency_us"]["p99"] == pytest.approx(100.0, abs=1e-9)
    assert s["latency_us"]["max"] == pytest.approx(101.0, abs=1e-9)
    # 1000 ticks: 990 at 10 us and 10 at 500 us: p99 sits on the edge of the slow tail.
    lat = np.concatenate((np.full(990, 10e-6), np.full(10, 500e-6)))
    s = simulation_summary(_result(np.ones(1001), latency=lat))
    assert s["latency_us"]["p50"] == pytest.approx(10.0)
    assert s["latency_us"]["p99"] == pytest.approx(10.0 + 0.01 * 490.0)
    assert s["deadline_misses"] == 0


class _TeleportPlant:
    """A plant that puts the arm at ``q_then`` from the second tick on, whatever it is sent."""

    def __init__(self, q_then):
        self.q_then = np.asarray(q_then, dtype=float)
        self.q = None

    def reset(self, q):
        self.q = np.array(q, dtype=float)

    def measure(self):
        return self.q.copy(), np.zeros_like(self.q)

    def apply(self, q, qd, qdd, t):
        self.q = self.q_then.copy()


def test_a_goal_touched_while_a_pair_is_inside_rho0_is_not_reached():
    # The arm is put exactly at its goal configuration, where link 2 is inside rho0 of a
    # circle: the goal's error is 0, but the run has not reached it.
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    theta = np.pi / 2 - 0.2
    q_goal = np.array([theta, 0.0, 0.0, 0.0])
    j = fk_joints(chain.link_lengths, chain.base, q_goal)
    goal = j[-1]
    on_link = j[1] + 0.1 * np.array([np.cos(theta), np.sin(theta)])  # on link 2
    normal = np.array([np.sin(theta), -np.cos(theta)])
    for inside, reached in ((True, False), (False, True)):
        gap = 0.01 if inside else 0.05  # the circle's surface 10 mm (50 mm) from link 2
        c = on_link + normal * (R + gap)
        sc = build_problem(chain, c[None], R, goal, q0, rho0=RHO0, self_collision=False,
                           profile="paper_c2")
        rho = link_sphere_distances(j[:-1], j[1:], chain.radii, c[None], np.array([R]))
        assert (rho.min() - RHO0 <= 0.0) == inside
        ctl = Controller(sc.problem, rate=100.0)
        res = simulate(sc.problem, q0, ctl, duration=0.1, tolerance=1e-6,
                       plant=_TeleportPlant(q_goal))
        assert res.error[-1] < 1e-9
        assert res.converged == reached
        assert (res.time_to_goal is not None) == reached
        assert simulation_summary(res)["converged"] == reached


# -- the clearance record among moving obstacles -----------------------------------------------


def test_each_ticks_clearance_is_measured_with_the_obstacles_where_they_are_then():
    # A circle on a path that comes at link 2 (on x = 0) at 0.6 m/s and leaves again,
    # 100 Hz: 6 mm per tick. Every tick's recorded clearance is the brute-force one with
    # the circle where its path puts it at that tick's time, and the run's exact minimum
    # (an obstacle pair: no self pairs here) is the smallest of them.
    near = R + RHO0 + 0.03
    times = np.array([0.0, 0.5, 1.0])
    pts = np.array([[0.4, 0.4], [near, 0.4], [0.4, 0.4]])
    path = PathMotion(times, pts)
    sc = _upright(pts[0])
    problem = sc.problem
    motion = WorldMotion(problem.world, {0: path})
    c = Controller(problem, rate=100.0)
    res = simulate(problem, sc.q0, c, motion=motion, duration=1.0, tolerance=1e-9)
    assert res.reason == "duration"
    chain = sc.chain
    j = fk_path(chain.link_lengths, chain.base, res.q)

    def where(t):  # the path, by hand
        w = min(t, 0.5) / 0.5 if t <= 0.5 else 1.0 - (t - 0.5) / 0.5
        return pts[0] + w * (pts[1] - pts[0])

    expect = np.array([
        link_sphere_distances(j[k, :-1], j[k, 1:], chain.radii, where(t)[None],
                              np.array([R])).min() - RHO0
        for k, t in enumerate(res.t)])
    np.testing.assert_allclose(res.clearance, expect, rtol=0, atol=1e-12)
    # The minimum is sharp: a record one tick off would miss it by millimetres.
    k = int(np.argmin(expect))
    assert 0 < k < res.t.size - 1
    assert min(expect[k + 1], expect[k - 1]) - expect[k] > 1e-3
    assert res.min_clearance == pytest.approx(expect.min(), abs=1e-12)
    assert simulation_summary(res)["min_clearance"] == pytest.approx(expect.min(), abs=1e-12)


def test_a_looping_path_is_where_it_was_after_many_periods():
    # A period that binary floating point cannot hold exactly (1.3 s).
    times = np.array([0.0, 0.4, 0.7, 1.3])
    pts = np.array([[0.0, 0.0], [0.3, 0.1], [0.1, 0.5], [0.0, 0.0]])
    m = PathMotion(times, pts, loop=True)
    for t in (0.0, 0.123, 0.4, 0.95, 1.2999):
        for n in (1, 17, 1000, 100_000):
            np.testing.assert_allclose(m.position(t + n * 1.3), m.position(t), rtol=0,
                                       atol=1e-9)
            np.testing.assert_allclose(m.velocity(t + n * 1.3 + 1e-7),
                                       m.velocity(t + 1e-7), rtol=0, atol=1e-6)
    # Through a world: the same place after a thousand periods.
    sc = _upright((1.0, 1.0))
    wm = WorldMotion(sc.problem.world, {0: PathMotion(times, pts + [1.0, 1.0], loop=True)})
    wm.apply(0.95)
    here = sc.problem.world.obstacle_positions().copy()
    wm.apply(0.95 + 1000 * 1.3)
    np.testing.assert_allclose(sc.problem.world.obstacle_positions(), here, atol=1e-9)
    # Not looping, the path holds its last point instead.
    held = PathMotion(times, pts + [0.0, 1.0])
    np.testing.assert_allclose(held.position(0.95 + 1000 * 1.3), [0.0, 1.0])


# -- limits on every path, the braking rule, the safe stop ---------------------------------


def _wall(fused, rate=1000.0, duration=0.95, **kw):
    """A stretched chain driven at full speed into a circle sitting on its goal.

    No filter and a weak repulsion, a high gain: nothing but the track check keeps the
    arm out of the circle's forbidden zone, which it meets at full speed.
    """
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.zeros(4)
    c = np.array([0.55, 0.6])
    sc = build_problem(chain, c[None], 0.15, c, q0, rho0=RHO0, k_rep=1e-6,
                       self_collision=False, profile="paper_c2")
    ctl = _controller(sc.problem, fused, rate=rate, filter="none", gain=20.0,
                      max_joint_acceleration=10.0, **kw)
    res = simulate(sc.problem, q0, ctl, duration=duration, tolerance=1e-3)
    return sc, ctl, res


@pytest.fixture(scope="module", params=[True, False], ids=["fused", "python"])
def wall(request):
    """The wall run on either tick (shared: it is the slowest)."""
    return _wall(request.param)


def _no_braking(monkeypatch):
    """Tracks that stop dead at the tick's end: the check without its braking part."""
    real = otg.build_track

    def tick_only(p, v, a, vt, amax, jmax, dt, track, nseg, p1, v1, a1):
        real(p, v, a, vt, amax, jmax, dt, track, nseg, p1, v1, a1)
        for i in range(p.shape[0]):
            for k in range(nseg[i]):
                if track[i, k, 0] >= dt:
                    track[i, k] = (dt, p1[i], 0.0, 0.0, 0.0)
                    nseg[i] = k + 1
                    break
        return dt

    monkeypatch.setattr(otg, "build_track", tick_only)


def test_the_braking_rule_keeps_the_arm_out_of_a_wall_it_meets_at_full_speed(wall):
    sc, ctl, res = wall
    assert np.max(np.abs(res.qd_cmd[:, 0])) == pytest.approx(1.0)  # it did come at full speed
    assert res.violations == 0 and res.min_clearance > 0.0
    assert "safe_stop" in res.kinds and "cut" in res.kinds


def test_without_the_braking_part_of_the_check_the_arm_enters_the_wall(monkeypatch):
    # The same run with the check proving the tick only (the Python tick, whose generator
    # can be patched): the arm cannot brake in time. So the wall is a scene where the
    # braking rule is what keeps rho0.
    _no_braking(monkeypatch)
    _, _, blind = _wall(False)
    assert blind.violations > 0 and blind.min_clearance < 0.0


def test_a_safe_stop_commands_the_braking_profile_never_a_jump_to_zero(wall):
    sc, ctl, res = wall
    stops = [k for k, kind in enumerate(res.kinds) if kind == "safe_stop"]
    assert len(stops) >= 3
    _within_limits(ctl, res, stops)
    a_dt = ctl.limits.acceleration * ctl.dt
    for k in stops:
        before, after = res.qd_cmd[k], res.qd_cmd[k + 1]
        # Slower, but by no more than the acceleration allows: a braking, not a stop.
        assert np.linalg.norm(after) < np.linalg.norm(before)
        fast = np.abs(before) > 2 * a_dt
        assert np.all(np.abs(after[fast]) >= np.abs(before[fast]) - a_dt[fast] * (1 + 1e-9))
        assert np.all(np.sign(after[fast]) == np.sign(before[fast]))


def _moving_run(center, velocity, rate, duration, fused):
    sc = _upright(center)
    problem = sc.problem
    motion = WorldMotion(problem.world, {0: ConstantVelocity(np.array(center, dtype=float),
                                                             np.array(velocity, dtype=float))})
    ctl = _controller(problem, fused, rate=rate)
    return ctl, simulate(problem, sc.q0, ctl, motion=motion, duration=duration, tolerance=1e-6)


@pytest.mark.parametrize(
    ("center", "velocity", "rate", "duration", "kinds"),
    [
        # Driven through link 2 at 3 m/s: it evades, then recovers once inside.
        ((0.4, 0.4), (-3.0, 0.0), 500.0, 0.4, ("evade", "recovery")),
        # Slower, from further, at 200 Hz: braking cannot be proved in time, it evades
        # (no longer stops in the circle's way) and recovers. Safe stops' limits are
        # checked among static walls (test_a_safe_stop_commands_the_braking_profile...).
        ((0.6, 0.4), (-1.5, 0.0), 200.0, 0.8, ("evade", "recovery")),
    ],
)
@TICKS
def test_every_path_is_within_the_limits(center, velocity, rate, duration, kinds, fused):
    ctl, res = _moving_run(center, velocity, rate, duration, fused)
    for kind in kinds:
        ticks = [k for k, x in enumerate(res.kinds) if x == kind]
        assert ticks, (kind, set(res.kinds))
        _within_limits(ctl, res, ticks)
    _within_limits(ctl, res, np.arange(res.ticks))
    counts = simulation_summary(res)
    assert counts["evasions"] == res.kinds.count("evade")
    assert counts["safe_stops"] == res.kinds.count("safe_stop")
    assert counts["recoveries"] == res.kinds.count("recovery")
    assert math.isfinite(counts["min_clearance"])
