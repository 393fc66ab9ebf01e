"""The controller's trajectory generator (kernels/otg.py) against ruckig and brute force.

ruckig's velocity interface without synchronisation is the reference of every tick
(``otg.step``); its trajectories (``Ruckig.calculate`` + ``Trajectory.at_time``) are the
reference of the tracks, densely sampled: positions, total variation, peak speed and
extent are each checked against that sampling, never against otg itself.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from newtonapf.control.limits import MAKER_LIMITS
from newtonapf.kernels import otg

ruckig = pytest.importorskip("ruckig")

VMAX = np.array([2.175] * 4 + [2.61] * 3)
AMAX = np.array(MAKER_LIMITS["panda"][0])
JMAX = np.array(MAKER_LIMITS["panda"][1])
N = 7


def _ruckig_tick(dt: float):
    """A ruckig velocity-interface generator of one tick, with Franka's limits."""
    gen = ruckig.Ruckig(N, dt)
    inp, out = ruckig.InputParameter(N), ruckig.OutputParameter(N)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.synchronization = ruckig.Synchronization.No
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = VMAX, AMAX, JMAX
    return gen, inp, out


def _random_state(rng):
    return (rng.normal(size=N), rng.uniform(-VMAX, VMAX), rng.uniform(-AMAX, AMAX))


@pytest.mark.parametrize("rate", [1000.0, 100.0])
def test_one_tick_equals_ruckig_from_random_states(rate):
    dt = 1.0 / rate
    gen, inp, out = _ruckig_tick(dt)
    rng = np.random.default_rng(int(rate))
    p1, v1, a1 = np.empty(N), np.empty(N), np.empty(N)
    for _ in range(400):
        p, v, a = _random_state(rng)
        vt = rng.uniform(-VMAX, VMAX)
        # Some joints already on their target: the profile is rest from the start.
        same = rng.random(N) < 0.15
        vt[same], a[same] = v[same], 0.0
        inp.current_position, inp.current_velocity, inp.current_acceleration = p, v, a
        inp.target_velocity = vt
        assert gen.update(inp, out) in (ruckig.Result.Working, ruckig.Result.Finished)
        otg.step(p, v, a, vt, AMAX, JMAX, dt, p1, v1, a1)
        np.testing.assert_allclose(p1, out.new_position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(v1, out.new_velocity, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a1, out.new_acceleration, rtol=0, atol=1e-9)


@pytest.mark.parametrize("rate", [1000.0, 100.0])
def test_a_random_walk_of_targets_follows_ruckig(rate):
    # The generator fed its own output tick after tick, as the controller does.
    dt = 1.0 / rate
    gen, inp, out = _ruckig_tick(dt)
    rng = np.random.default_rng(7 + int(rate))
    p, v, a = np.zeros(N), np.zeros(N), np.zeros(N)
    inp.current_position, inp.current_velocity, inp.current_acceleration = p, v, a
    p1, v1, a1 = np.empty(N), np.empty(N), np.empty(N)
    vt = np.zeros(N)
    for k in range(3000 if rate > 500 else 600):
        if k % 5 == 0:
            vt = np.clip(vt + rng.normal(size=N) * 0.6, -VMAX, VMAX)
        inp.target_velocity = vt
        gen.update(inp, out)
        otg.step(p, v, a, vt, AMAX, JMAX, dt, p1, v1, a1)
        np.testing.assert_allclose(p1, out.new_position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(v1, out.new_velocity, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a1, out.new_acceleration, rtol=0, atol=1e-9)
        out.pass_to_input(inp)
        p, v, a = p1.copy(), v1.copy(), a1.copy()


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    targets=st.lists(st.lists(st.floats(-1.0, 1.0), min_size=N, max_size=N), min_size=1,
                     max_size=6),
    hold=st.integers(1, 60),
    rate=st.sampled_from([1000.0, 100.0]),
    scale=st.floats(0.05, 1.0),
)
def test_every_tick_is_within_the_limits(targets, hold, rate, scale):
    # Targets within vmax, each held a while: per tick |dv| <= a dt, |da| <= j dt, and the
    # speed never leaves vmax (a smaller amax stretches the profiles over many ticks).
    dt = 1.0 / rate
    amax, jmax = AMAX * scale, JMAX * scale
    p, v, a = np.zeros(N), np.zeros(N), np.zeros(N)
    p1, v1, a1 = np.empty(N), np.empty(N), np.empty(N)
    for frac in targets:
        vt = np.array(frac) * VMAX
        for _ in range(hold):
            otg.step(p, v, a, vt, amax, jmax, dt, p1, v1, a1)
            assert np.all(np.abs(v1 - v) <= amax * dt * (1 + 1e-12) + 1e-15)
            assert np.all(np.abs(a1 - a) <= jmax * dt * (1 + 1e-12) + 1e-12)
            assert np.all(np.abs(a1) <= amax * (1 + 1e-12))
            assert np.all(np.abs(v1) <= VMAX * (1 + 1e-12))
            # The position is the integral of the velocity (a cubic in the tick).
            assert np.all(np.abs(p1 - p - 0.5 * (v + v1) * dt) <= jmax * dt**3 / 6 + 1e-15)
            p, v, a = p1.copy(), v1.copy(), a1.copy()


# -- tracks ------------------------------------------------------------------------------


def _reference_track(p, v, a, vt, dt):
    """The track by ruckig: the tick's profile toward vt, then from its end to rest.

    Returns a function t -> (positions, velocities) for arrays of times, and the time
    at which every joint is at rest.
    """

    def trajectory(p0, v0, a0, target):
        gen = ruckig.Ruckig(N)
        inp = ruckig.InputParameter(N)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.synchronization = ruckig.Synchronization.No
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = VMAX, AMAX, JMAX
        inp.current_position, inp.current_velocity, inp.current_acceleration = p0, v0, a0
        inp.target_velocity = target
        traj = ruckig.Trajectory(N)
        gen.calculate(inp, traj)
        return traj

    first = trajectory(p, v, a, vt)
    p1, v1, a1 = (np.array(x) for x in first.at_time(dt))
    second = trajectory(p1, v1, a1, np.zeros(N))
    rest = dt + float(np.max(second.independent_min_durations))

    def at(ts):
        pos, vel = np.empty((len(ts), N)), np.empty((len(ts), N))
        for k, t in enumerate(ts):
            traj, tt = (first, t) if t <= dt else (second, t - dt)
            x, xd, _ = traj.at_time(tt)
            pos[k], vel[k] = x, xd
        return pos, vel

    return at, rest, (p1, v1, a1)


def _track(p, v, a, vt, dt):
    track = np.zeros((N, otg.TRACK_ROWS, 5))
    nseg = np.zeros(N, dtype=np.int64)
    p1, v1, a1 = np.empty(N), np.empty(N), np.empty(N)
    rest = otg.build_track(p, v, a, vt, AMAX, JMAX, dt, track, nseg, p1, v1, a1)
    return track, nseg, rest, (p1, v1, a1)


def _states():
    """Start states and targets, among them tracks that reverse within a segment."""
    rng = np.random.default_rng(11)
    out = []
    for _ in range(6):
        p, v, a = _random_state(rng)
        out.append((p, v, a, rng.uniform(-VMAX, VMAX)))
    # Reversals: moving one way, target the other way (the velocity crosses 0 while the
    # jerk is constant), and braking from a small speed against a large acceleration
    # (the stop overshoots through 0 and comes back).
    v = VMAX * np.array([1.0, 0.6, -0.8, 0.004, -0.004, 0.3, 0.0])
    a = AMAX * np.array([1.0, -0.5, 0.2, -1.0, 1.0, -1.0, 0.9])
    out.append((np.zeros(N), v, a, -v))
    out.append((np.zeros(N), v, a, np.zeros(N)))
    return out


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
@pytest.mark.parametrize("case", range(8))
def test_the_track_and_its_measures_against_dense_sampling(dt, case):
    p, v, a, vt = _states()[case]
    track, nseg, rest, end = _track(p, v, a, vt, dt)
    ref, ref_rest, ref_end = _reference_track(p, v, a, vt, dt)
    assert rest == pytest.approx(ref_rest, abs=1e-9)
    for mine, theirs in zip(end, ref_end, strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-9)
    ts = np.unique(np.concatenate((np.linspace(0.0, dt, 201),
                                   np.linspace(dt, rest * 1.05, 4001))))
    h = float(np.max(np.diff(ts)))
    # Between samples an extreme of the position (v = 0, |p''| <= amax) can hide by at
    # most this [rad]; an extreme of the speed (a = 0, |v''| <= jmax) by jmax h^2 / 8.
    hide_p = AMAX * h * h / 8
    pos, vel = ref(ts)
    # sample: the position anywhere on the track, beyond rest too.
    q = np.empty(N)
    for k in range(0, ts.size, 37):
        otg.sample(track, nseg, ts[k], q)
        np.testing.assert_allclose(q, pos[k], rtol=0, atol=1e-9)
    # extent: the smallest and largest positions of the whole track.
    lo, hi = np.empty(N), np.empty(N)
    otg.extent(track, nseg, lo, hi)
    _between(lo, pos.min(axis=0) - hide_p, pos.min(axis=0))
    _between(hi, pos.max(axis=0), pos.max(axis=0) + hide_p)
    # variation and peak_speed from several instants: the sampled total variation and
    # the sampled largest speed from there on (to rest, and over the tick).
    out = np.empty(N)
    for t0 in (0.0, 0.3 * dt, dt, 0.5 * (dt + rest)):
        for t1 in ((dt, np.inf) if t0 < dt else (np.inf,)):
            w = np.linspace(t0, min(t1, rest * 1.05), 3001)
            hw = w[1] - w[0]
            pw, vw = ref(w)
            otg.variation(track, nseg, t0, t1, out)
            tv = np.abs(np.diff(pw, axis=0)).sum(axis=0)
            _between(out, tv, tv + AMAX * hw * hw)  # at most a few reversals
            if t1 == np.inf:
                otg.peak_speed(track, nseg, t0, out)
                peak = np.abs(vw).max(axis=0)
                _between(out, peak, peak + JMAX * hw * hw / 8)


def _between(x, lo, hi, tol=1e-10):
    """Every x within [lo - tol, hi + tol]: a sampled bound below, its gap above."""
    assert np.all(x >= lo - tol), (x - lo)
    assert np.all(x <= hi + tol), (x - hi)


def test_the_reversing_cases_do_reverse_within_a_segment():
    # The cases above that are meant to reverse do: their travel exceeds their net
    # displacement, and some joint's velocity changes sign inside one segment.
    for case in (6, 7):
        p, v, a, vt = _states()[case]
        track, nseg, rest, _ = _track(p, v, a, vt, 1e-2)
        ref, _, _ = _reference_track(p, v, a, vt, 1e-2)
        pos, vel = ref(np.linspace(0.0, rest, 3000))
        travel = np.abs(np.diff(pos, axis=0)).sum(axis=0)
        net = np.abs(pos[-1] - pos[0])
        assert np.any(travel > net + 1e-6)
        inside = False
        for i in range(N):
            for k in range(nseg[i] - 1):
                t0, t1 = track[i, k, 0], track[i, k + 1, 0]
                r = track[i, k]
                x = np.linspace(0.0, t1 - t0, 50)
                s = np.sign(r[2] + x * (r[3] + 0.5 * r[4] * x))
                inside |= bool(np.any(s[1:] * s[:-1] < 0))
        assert inside


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), dt=st.sampled_from([1e-3, 1e-2]),
       t0=st.floats(0.0, 1.0), t1=st.floats(0.0, 1.0))
def test_variation_of_any_window_is_the_sampled_travel(seed, dt, t0, t1):
    rng = np.random.default_rng(seed)
    p, v, a = _random_state(rng)
    vt = rng.uniform(-VMAX, VMAX) * (rng.random(N) < 0.8)
    track, nseg, rest, _ = _track(p, v, a, vt, dt)
    lo_t, hi_t = sorted((t0 * rest, t1 * rest))
    ts = np.linspace(lo_t, hi_t, 3001)
    q = np.empty(N)
    pos = np.empty((ts.size, N))
    for k, t in enumerate(ts):
        otg.sample(track, nseg, t, q)
        pos[k] = q
    out = np.empty(N)
    otg.variation(track, nseg, lo_t, hi_t, out)
    tv = np.abs(np.diff(pos, axis=0)).sum(axis=0)
    # Sampling can only miss travel near a reversal, by O(step^2).
    np.testing.assert_allclose(out, tv, rtol=1e-5, atol=1e-9)
    assert np.all(out >= tv - 1e-12)
