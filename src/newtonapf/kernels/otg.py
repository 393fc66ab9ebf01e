"""Compiled online trajectory generation: jerk-limited velocity tracking, one joint at a time.

Each joint follows the time-optimal profile from its state ``(v, a)`` to a target
velocity ``vt`` with zero acceleration, within ``|a| <= amax`` and ``|jerk| <= jmax``
(the velocity interface of an online trajectory generator, as ruckig's
``ControlInterface.Velocity`` without synchronisation). The profile has at most three
phases of constant jerk:

1. jerk ``sigma jmax`` for ``t1``, from ``a`` to the peak acceleration ``ap``;
2. jerk 0 for ``t2`` at ``ap`` (only when ``|ap|`` is capped at ``amax``);
3. jerk ``-sigma jmax`` for ``t3 = |ap| / jmax``, back to ``a = 0`` at ``v = vt``;

then rest at ``vt``. ``sigma = +1`` when ramping the acceleration to zero now would end
below the target (``v + a |a| / (2 jmax) < vt``), else -1. With ``s = sigma``,
``ap = s min(amax, sqrt(jmax s (vt - v) + a^2 / 2))`` and, when capped,
``t2 = (s (vt - v) - (2 ap^2 - a^2) / (2 jmax)) / |ap|``.

The velocity never passes beyond ``max(|v|, |vt|, |v + a |a| / (2 jmax)|)``, so a state
that came from such profiles toward targets within the velocity limit stays within it.

A *track* is one joint's motion as constant-jerk segments, rows ``(t_start, p, v, a,
jerk)`` of an ``(nq, K, 5)`` array with ``nseg[j]`` rows used, the last one lasting
forever (jerk and acceleration 0). :func:`build_track` makes the track of one control
tick toward the target followed by the braking profile to rest, which the controller's
safety check proves clear (:mod:`newtonapf.control.braking`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

TRACK_ROWS = 8
"""Segments of a track: up to 4 in the tick, up to 3 while braking, and rest."""


@njit(cache=True, nogil=True)
def profile(v, a, vt, amax, jmax):
    """Phases of the time-optimal profile from ``(v, a)`` to ``(vt, 0)`` for one joint.

    Args:
        v: Velocity [rad/s].
        a: Acceleration [rad/s^2], ``|a| <= amax``.
        vt: Target velocity [rad/s].
        amax: Acceleration limit [rad/s^2], > 0.
        jmax: Jerk limit [rad/s^3], > 0.

    Returns:
        ``(j1, t1, t2, j3, t3)``: phase 1's jerk and duration, phase 2's duration (jerk
        0), phase 3's jerk and duration [rad/s^3, s].
    """
    if a > amax:
        a = amax
    elif a < -amax:
        a = -amax
    ramp = v + a * abs(a) / (2.0 * jmax)
    s = 1.0 if vt >= ramp else -1.0
    dv = s * (vt - v)
    am = s * a
    sq = jmax * dv + 0.5 * am * am
    ap = np.sqrt(sq) if sq > 0.0 else 0.0
    t2 = 0.0
    if ap > amax:
        ap = amax
        t2 = (dv - (2.0 * ap * ap - am * am) / (2.0 * jmax)) / ap
        if t2 < 0.0:
            t2 = 0.0
    t1 = (ap - am) / jmax
    if t1 < 0.0:
        t1 = 0.0
    t3 = ap / jmax
    return s * jmax, t1, t2, -s * jmax, t3


@njit(cache=True, nogil=True)
def advance(p, v, a, j, t):
    """State after ``t`` [s] of constant jerk ``j`` from ``(p, v, a)``: ``(p, v, a)``."""
    return (p + t * (v + t * (0.5 * a + t * j / 6.0)), v + t * (a + 0.5 * j * t), a + j * t)


@njit(cache=True, nogil=True)
def _append(track, nseg, i, t, p, v, a, j):
    k = nseg[i]
    track[i, k, 0] = t
    track[i, k, 1] = p
    track[i, k, 2] = v
    track[i, k, 3] = a
    track[i, k, 4] = j
    nseg[i] = k + 1


@njit(cache=True, nogil=True)
def _follow(p, v, a, vt, amax, jmax, t0, span, track, nseg, i):
    """Follow the profile toward ``vt`` from ``(p, v, a)`` for ``span`` [s] (inf: to its end).

    Appends the segments to joint ``i``'s track when ``nseg[i] >= 0`` (their start times
    offset by ``t0``). At the end of the last phase the state is snapped onto the target
    (``v = vt``, ``a = 0``), so rounding leaves no residue.

    Returns:
        ``(p, v, a, t)``: the state reached and the time [s] it took (<= ``span``).
    """
    if a > amax:
        a = amax
    elif a < -amax:
        a = -amax
    j1, t1, t2, j3, t3 = profile(v, a, vt, amax, jmax)
    t = 0.0
    for k in range(3):
        if k == 0:
            jk, tk = j1, t1
        elif k == 1:
            jk, tk = 0.0, t2
        else:
            jk, tk = j3, t3
        if tk <= 0.0:
            continue
        d = tk if t + tk <= span else span - t
        if d <= 0.0:
            return p, v, a, t
        if nseg[i] >= 0:
            _append(track, nseg, i, t0 + t, p, v, a, jk)
        p, v, a = advance(p, v, a, jk, d)
        t += d
        if d < tk:
            return p, v, a, t
    return p, vt, 0.0, t


@njit(cache=True, nogil=True)
def step(p, v, a, vt, amax, jmax, dt, p1, v1, a1):
    """One tick of the generator for every joint: the state after ``dt`` toward ``vt``.

    Args:
        p: (nq,) positions now [rad].
        v: (nq,) velocities now [rad/s].
        a: (nq,) accelerations now [rad/s^2].
        vt: (nq,) target velocities [rad/s].
        amax: (nq,) acceleration limits [rad/s^2].
        jmax: (nq,) jerk limits [rad/s^3].
        dt: Tick length [s].
        p1: (nq,) filled with the positions after ``dt``.
        v1: (nq,) filled with the velocities after ``dt``.
        a1: (nq,) filled with the accelerations after ``dt``.
    """
    none = np.full(1, -1, dtype=np.int64)
    scratch = np.zeros((1, 1, 5))
    for i in range(p.shape[0]):
        pi, vi, ai, t = _follow(p[i], v[i], a[i], vt[i], amax[i], jmax[i], 0.0, dt,
                                scratch, none, 0)
        if t < dt:  # at rest on the target for the rest of the tick
            pi += vi * (dt - t)
        p1[i], v1[i], a1[i] = pi, vi, ai


@njit(cache=True, nogil=True)
def build_track(p, v, a, vt, amax, jmax, dt, track, nseg, p1, v1, a1):
    """The track of one tick toward ``vt``, then the braking profile to rest.

    Args:
        p: (nq,) positions now [rad].
        v: (nq,) velocities now [rad/s].
        a: (nq,) accelerations now [rad/s^2].
        vt: (nq,) target velocities of the tick [rad/s].
        amax: (nq,) acceleration limits [rad/s^2].
        jmax: (nq,) jerk limits [rad/s^3].
        dt: Tick length [s].
        track: (nq, :data:`TRACK_ROWS`, 5) filled with the segments.
        nseg: (nq,) int64, filled with each joint's segment count.
        p1: (nq,) filled with the positions at the tick's end.
        v1: (nq,) filled with the velocities at the tick's end.
        a1: (nq,) filled with the accelerations at the tick's end.

    Returns:
        The time [s] from now at which every joint is at rest.
    """
    end = dt
    for i in range(p.shape[0]):
        nseg[i] = 0
        pi, vi, ai, t = _follow(p[i], v[i], a[i], vt[i], amax[i], jmax[i], 0.0, dt,
                                track, nseg, i)
        if t < dt:
            _append(track, nseg, i, t, pi, vi, 0.0, 0.0)
            pi += vi * (dt - t)
        p1[i], v1[i], a1[i] = pi, vi, ai
        pi, vi, ai, tb = _follow(pi, vi, ai, 0.0, amax[i], jmax[i], dt, np.inf, track, nseg, i)
        _append(track, nseg, i, dt + tb, pi, 0.0, 0.0, 0.0)
        if dt + tb > end:
            end = dt + tb
    return end


@njit(cache=True, nogil=True)
def _segment(track, nseg, i, t):
    """Index of joint ``i``'s segment that holds time ``t``."""
    k = 0
    for m in range(1, nseg[i]):
        if track[i, m, 0] <= t:
            k = m
        else:
            break
    return k


@njit(cache=True, nogil=True)
def sample(track, nseg, t, q):
    """Fill ``q`` (nq,) with every joint's position at time ``t`` [s] on the track."""
    for i in range(q.shape[0]):
        k = _segment(track, nseg, i, t)
        r = track[i, k]
        dt = t - r[0]
        if dt < 0.0:
            dt = 0.0
        q[i] = r[1] + dt * (r[2] + dt * (0.5 * r[3] + dt * r[4] / 6.0))


@njit(cache=True, nogil=True)
def _variation(p, v, a, j, t0, t1):
    """Total variation of the position over ``[t0, t1]`` of one constant-jerk segment.

    The position is monotone between the zeros of the velocity (a quadratic), so the
    variation is the sum of the position's changes over the pieces they cut.
    """
    cuts = np.empty(4)
    n = 0
    cuts[n] = t0
    n += 1
    # Roots of v + a tau + j tau^2 / 2 = 0.
    if j != 0.0:
        disc = a * a - 2.0 * j * v
        if disc > 0.0:
            sq = np.sqrt(disc)
            for r in ((-a - sq) / j, (-a + sq) / j):
                if t0 < r < t1:
                    cuts[n] = r
                    n += 1
            if n == 3 and cuts[1] > cuts[2]:
                cuts[1], cuts[2] = cuts[2], cuts[1]
    elif a != 0.0:
        r = -v / a
        if t0 < r < t1:
            cuts[n] = r
            n += 1
    cuts[n] = t1
    n += 1
    total = 0.0
    for m in range(n - 1):
        x0 = cuts[m]
        x1 = cuts[m + 1]
        y0 = x0 * (v + x0 * (0.5 * a + x0 * j / 6.0))
        y1 = x1 * (v + x1 * (0.5 * a + x1 * j / 6.0))
        total += abs(y1 - y0)
    return total


@njit(cache=True, nogil=True)
def variation(track, nseg, t0, t1, out):
    """Fill ``out`` (nq,) with each joint's total travel [rad] over ``[t0, t1]`` [s].

    ``t1 = inf`` measures to rest.
    """
    for i in range(out.shape[0]):
        total = 0.0
        for k in range(nseg[i]):
            ts = track[i, k, 0]
            te = track[i, k + 1, 0] if k + 1 < nseg[i] else np.inf
            lo = t0 if t0 > ts else ts
            hi = t1 if t1 < te else te
            if hi <= lo:
                continue
            if k + 1 == nseg[i]:
                continue  # the last row is rest: no travel
            r = track[i, k]
            total += _variation(r[1], r[2], r[3], r[4], lo - ts, hi - ts)
        out[i] = total


@njit(cache=True, nogil=True)
def peak_speed(track, nseg, t, out):
    """Fill ``out`` (nq,) with each joint's largest ``|v|`` [rad/s] from time ``t`` on."""
    for i in range(out.shape[0]):
        best = 0.0
        for k in range(nseg[i]):
            ts = track[i, k, 0]
            te = track[i, k + 1, 0] if k + 1 < nseg[i] else ts
            if te < t and k + 1 < nseg[i]:
                continue
            r = track[i, k]
            lo = t - ts if t > ts else 0.0
            hi = te - ts
            if hi < lo:
                hi = lo
            v, a, j = r[2], r[3], r[4]
            for x in (lo, hi):
                s = abs(v + x * (a + 0.5 * j * x))
                if s > best:
                    best = s
            if j != 0.0:
                x = -a / j
                if lo < x < hi:
                    s = abs(v + x * (a + 0.5 * j * x))
                    if s > best:
                        best = s
        out[i] = best


@njit(cache=True, nogil=True)
def extent(track, nseg, lo, hi):
    """Fill ``lo``/``hi`` (nq,) with each joint's smallest and largest position on the track."""
    for i in range(lo.shape[0]):
        mn = track[i, 0, 1]
        mx = mn
        for k in range(nseg[i]):
            r = track[i, k]
            dur = (track[i, k + 1, 0] - r[0]) if k + 1 < nseg[i] else 0.0
            p, v, a, j = r[1], r[2], r[3], r[4]
            xs = np.empty(4)
            n = 0
            xs[n] = 0.0
            n += 1
            xs[n] = dur
            n += 1
            if j != 0.0:
                disc = a * a - 2.0 * j * v
                if disc >= 0.0:
                    sq = np.sqrt(disc)
                    for x in ((-a - sq) / j, (-a + sq) / j):
                        if 0.0 < x < dur:
                            xs[n] = x
                            n += 1
            elif a != 0.0:
                x = -v / a
                if 0.0 < x < dur:
                    xs[n] = x
                    n += 1
            for m in range(n):
                x = xs[m]
                y = p + x * (v + x * (0.5 * a + x * j / 6.0))
                if y < mn:
                    mn = y
                if y > mx:
                    mx = y
        lo[i] = mn
        hi[i] = mx


ROOM_BISECTIONS = 20
"""Halvings :func:`within_room` spends on a joint whose track leaves its room (a
fraction of the target to about 1e-6)."""


@njit(cache=True, nogil=True)
def _leaves(p, v, a, vt, amax, jmax, dt, lo, hi, track, nseg, p1, v1, a1, ext_lo, ext_hi):
    """Whether one joint's track (arrays of length 1) toward ``vt`` leaves ``[lo, hi]``."""
    tv = np.empty(1)
    tv[0] = vt
    build_track(p, v, a, tv, amax, jmax, dt, track, nseg, p1, v1, a1)
    extent(track, nseg, ext_lo, ext_hi)
    return ext_lo[0] < lo or ext_hi[0] > hi


@njit(cache=True, nogil=True)
def within_room(p, v, a, vt, amax, jmax, dt, lo, hi, out):
    """Each joint's target cut back just enough that its track stays within its room.

    A joint whose track toward ``vt[i]`` (one tick, then braking to rest) keeps within
    ``[lo[i], hi[i]]`` keeps its target; one whose track leaves it gets the largest
    fraction ``s vt[i]``, ``s`` in [0, 1] by :data:`ROOM_BISECTIONS` halvings, whose track
    stays in (0 when even braking now leaves it: no target can help that joint). Joints
    are independent, so one joint near its limit no longer holds back the others, as
    cutting the whole command would.

    Args:
        p: (nq,) positions now [rad].
        v: (nq,) velocities now [rad/s].
        a: (nq,) accelerations now [rad/s^2].
        vt: (nq,) target velocities [rad/s].
        amax: (nq,) acceleration limits [rad/s^2].
        jmax: (nq,) jerk limits [rad/s^3].
        dt: Tick length [s].
        lo: (nq,) lowest position a track may reach [rad].
        hi: (nq,) highest position a track may reach [rad].
        out: (nq,) filled with the targets [rad/s] (may be ``vt`` itself).

    Returns:
        How many joints were cut back.
    """
    track = np.zeros((1, TRACK_ROWS, 5))
    nseg = np.zeros(1, dtype=np.int64)
    p1, v1, a1 = np.empty(1), np.empty(1), np.empty(1)
    e_lo, e_hi = np.empty(1), np.empty(1)
    cut = 0
    for i in range(p.shape[0]):
        target = vt[i]
        out[i] = target
        pi, vi, ai = p[i:i + 1], v[i:i + 1], a[i:i + 1]
        am, jm = amax[i:i + 1], jmax[i:i + 1]
        if not _leaves(pi, vi, ai, target, am, jm, dt, lo[i], hi[i], track, nseg, p1, v1,
                       a1, e_lo, e_hi):
            continue
        cut += 1
        good, bad = 0.0, 1.0
        if _leaves(pi, vi, ai, 0.0, am, jm, dt, lo[i], hi[i], track, nseg, p1, v1, a1,
                   e_lo, e_hi):
            out[i] = 0.0
            continue
        for _ in range(ROOM_BISECTIONS):
            mid = 0.5 * (good + bad)
            if _leaves(pi, vi, ai, mid * target, am, jm, dt, lo[i], hi[i], track, nseg, p1,
                       v1, a1, e_lo, e_hi):
                bad = mid
            else:
                good = mid
        out[i] = good * target
    return cut


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [profile, advance, step, build_track, sample, variation, peak_speed, extent,
            within_room]


def warm_up() -> None:
    """Compile (or load) every kernel once, outside any timing."""
    n = 2
    z = np.zeros(n)
    one = np.ones(n)
    p1, v1, a1 = np.empty(n), np.empty(n), np.empty(n)
    step(z, z, z, one, one, one, 0.01, p1, v1, a1)
    track = np.zeros((n, TRACK_ROWS, 5))
    nseg = np.zeros(n, dtype=np.int64)
    build_track(z, z, z, one, one, one, 0.01, track, nseg, p1, v1, a1)
    q = np.empty(n)
    sample(track, nseg, 0.005, q)
    variation(track, nseg, 0.0, np.inf, q)
    peak_speed(track, nseg, 0.0, q)
    extent(track, nseg, p1, v1)
    within_room(z, z, z, one, one, one, 0.01, -one, one, q)
