"""The robot-independent parts of the compiled control tick.

The fused ticks (:mod:`newtonapf.kernels.tick_planar`, :mod:`newtonapf.kernels.
tick_spatial`) run the controller's tick of docs/control.md in one njit call. What does
not depend on the robot's kinematics lives here, written as the reference does it
(:mod:`newtonapf.control.law`, :mod:`newtonapf.control.filter`,
:mod:`newtonapf.control.check`), so the compiled tick and the Python tick make the same
decisions on the same numbers.

Configuration array ``cfg`` (see the ``CFG_*`` indices): tick length, the law's gain,
the barrier rate, the horizon, the rows' penalties, the check's query budget, the
method, momentum's beta, the damping rule's shift and floor, whether the filter is
on, the sweep rows' reach, the self pairs' margin
(:data:`newtonapf.control.filter.SELF_MARGIN`) and whether the tick follows a route
(the fallback's waypoint is then given in ``target``, and the displacement target is
the way to it instead of the method's direction: :mod:`newtonapf.control.route`), with
the obstacle pairs' margin while it does
(:data:`newtonapf.control.filter.ROUTE_MARGIN`).
Memory array ``mem`` (nq + 2,): Newton's Levenberg-Marquardt boost, whether momentum has
a velocity, and that velocity.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import otg, qp
from newtonapf.kernels.linalg import safeguarded_step

(CFG_DT, CFG_GAIN, CFG_GAMMA, CFG_HORIZON, CFG_HARD, CFG_SOFT, CFG_MAX_EVALS, CFG_METHOD,
 CFG_BETA, CFG_SHIFT, CFG_FLOOR, CFG_FILTER, CFG_SWEEP_REACH, CFG_SELF_MARGIN,
 CFG_ROUTE, CFG_ROUTE_MARGIN) = range(16)
CFG_SIZE = 16

NEWTON, GD, MOMENTUM = 0, 1, 2
"""Method codes of ``cfg[CFG_METHOD]``, in :data:`newtonapf.solver.directions.METHODS`'s order."""

(NOMINAL, CUT, SAFE_STOP, EVADE, RECOVERY, FAILURE) = range(6)
"""Tick kinds, in :data:`newtonapf.control.controller.KINDS`' order."""

BLOCK_NONE, BLOCK_OBSTACLE, BLOCK_MOVING, BLOCK_SELF, BLOCK_LIMIT, BLOCK_BUDGET = range(6)
"""What refused a track (:class:`newtonapf.control.check.TrackCheck`'s blockers)."""

MIN_ADVANCE = 1e-7
"""As :data:`newtonapf.control.check.MIN_ADVANCE`."""

VIOLATION_TOL = 1e-6
"""As :data:`newtonapf.control.filter.VIOLATION_TOL`."""

RECOVERY_FLOOR = 1e-3
"""As the recovery's weight floor (:mod:`newtonapf.control.recovery`)."""

CUTS = (1.0, 0.5, 0.25)
"""As :data:`newtonapf.control.controller.CUTS`."""


@njit(cache=True, nogil=True)
def braking_speed(room, amax, jmax):
    """As :func:`newtonapf.control.law.braking_speed`, for one joint."""
    r = room if room > 0.0 else 0.0
    small = np.cbrt(r * r * jmax)
    if small < amax * amax / jmax:
        return small
    h = amax / (2.0 * jmax)
    return amax * (np.sqrt(h * h + 2.0 * r / amax) - h)


@njit(cache=True, nogil=True)
def target_box(q, room_lo, room_hi, has_room, vmax, amax, jmax, lo, hi):
    """The filter's box: the speed limits, and each joint's braking room before its limit."""
    for k in range(q.shape[0]):
        if has_room:
            up = braking_speed(room_hi[k] - q[k], amax[k], jmax[k])
            down = braking_speed(q[k] - room_lo[k], amax[k], jmax[k])
            hi[k] = min(vmax[k], up)
            lo[k] = -min(vmax[k], down)
        else:
            hi[k] = vmax[k]
            lo[k] = -vmax[k]


@njit(cache=True, nogil=True)
def scale_to_limits(v, vmax, out):
    """As :func:`newtonapf.control.law.scale_to_limits`, into ``out``."""
    ratio = 0.0
    for k in range(v.shape[0]):
        r = abs(v[k]) / vmax[k]
        if r > ratio:
            ratio = r
    for k in range(v.shape[0]):
        out[k] = v[k] / ratio if ratio > 1.0 else v[k]


@njit(cache=True, nogil=True)
def full_speed(d, vmax, out):
    """As :func:`newtonapf.control.law.full_speed`, into ``out``."""
    ratio = 0.0
    for k in range(d.shape[0]):
        r = abs(d[k]) / vmax[k]
        if r > ratio:
            ratio = r
    for k in range(d.shape[0]):
        out[k] = d[k] / ratio if ratio > 0.0 else 0.0


@njit(cache=True, nogil=True)
def filter_solve(nominal, vmax, lo, hi, rows, b, nrow, nhard, cfg, lam, nlam, out):
    """The filter's QP on its first ``nrow`` rows (``nhard`` hard ones), as the reference.

    Rows are normalised to ``|a_k * vmax| = 1`` (those of norm <= 1e-12 dropped), hard
    rows weigh ``cfg[CFG_HARD]``, soft ones ``cfg[CFG_SOFT]``; ``lam`` (its first
    ``nlam[0]`` entries) is the previous tick's multipliers, used as the warm start when
    the row count is the same, and overwritten with this tick's.

    Returns:
        ``(infeasible, hard rows kept, soft rows kept)``.
    """
    n = nominal.shape[0]
    if nrow == 0:
        for k in range(n):
            v = nominal[k]
            out[k] = lo[k] if v < lo[k] else (hi[k] if v > hi[k] else v)
        return False, 0, 0
    a = np.empty((nrow, n))
    bb = np.empty(nrow)
    mu = np.empty(nrow)
    norms = np.empty(nrow)
    m = 0
    hard = 0
    for r in range(nrow):
        s = 0.0
        for k in range(n):
            x = rows[r, k] * vmax[k]
            s += x * x
        s = np.sqrt(s)
        if s > 1e-12:
            for k in range(n):
                a[m, k] = rows[r, k] / s
            bb[m] = b[r] / s
            mu[m] = cfg[CFG_HARD] if r < nhard else cfg[CFG_SOFT]
            norms[m] = s
            if r < nhard:
                hard += 1
            m += 1
    w = np.empty(n)
    for k in range(n):
        w[k] = 1.0 / (vmax[k] * vmax[k])
    warm = np.zeros(m)
    if nlam[0] == m:
        for r in range(m):
            warm[r] = lam[r]
    qp.solve(nominal, w, lo, hi, a[:m], bb[:m], mu[:m], warm, out)
    for r in range(m):
        lam[r] = warm[r]
    nlam[0] = m
    worst = -np.inf
    for r in range(hard):
        s = bb[r]
        for k in range(n):
            s -= a[r, k] * out[k]
        if s > worst:
            worst = s
    return (hard > 0 and worst > VIOLATION_TOL), hard, m - hard


HOLD_GAP = 1e-3
"""As :data:`newtonapf.control.controller.HOLD_GAP` [rad]."""


@njit(cache=True, nogil=True)
def held(q, g, room_lo, room_hi):
    """As :meth:`newtonapf.control.controller.Controller._held`, for one joint."""
    return (q <= room_lo + HOLD_GAP and g > 0.0) or (q >= room_hi - HOLD_GAP and g < 0.0)


@njit(cache=True, nogil=True)
def free_index(free):
    """(F,) int64 the indices of the ``free`` (nq,) joints, in order."""
    nfree = 0
    for i in range(free.shape[0]):
        if free[i]:
            nfree += 1
    idx = np.empty(nfree, dtype=np.int64)
    c = 0
    for i in range(free.shape[0]):
        if free[i]:
            idx[c] = i
            c += 1
    return idx


@njit(cache=True, nogil=True)
def scatter(idx, values, d):
    """``d[idx] = values``: a direction over the free joints (F,) into all of them."""
    for a in range(idx.shape[0]):
        d[idx[a]] = values[a]


@njit(cache=True, nogil=True)
def free_gradient(g, free, d):
    """``d = -g`` on the ``free`` joints (the gradient methods' raw direction)."""
    for i in range(d.shape[0]):
        if free[i]:
            d[i] = -g[i]


@njit(cache=True, nogil=True)
def solve_free(g, h, scale, free, cfg, mem, d):
    """The method's raw direction over the joints ``free`` into ``d`` (0 elsewhere).

    Newton's is the safeguarded rule's ``-(H + lambda I)^-1 g`` on the free joints, with
    ``lambda0 = (floor + boost) * scale`` (as :func:`newtonapf.solver.newton.newton_step`
    with :class:`~newtonapf.solver.directions.NewtonDirection`'s boost); the gradient
    methods' is ``-g``.

    Returns:
        ``(ok, lambda)``: ok is False on a numerical failure (a non-finite H or g);
        lambda is Newton's damping (0 for the gradient methods and for a zero g).
    """
    d[:] = 0.0
    lam = 0.0
    if int(cfg[CFG_METHOD]) == NEWTON:
        idx = free_index(free)
        nfree = idx.shape[0]
        gf = np.empty(nfree)
        hf = np.empty((nfree, nfree))
        anyg = False
        for a in range(nfree):
            gf[a] = g[idx[a]]
            if gf[a] != 0.0:
                anyg = True
            for bb in range(nfree):
                hf[a, bb] = h[idx[a], idx[bb]]
        if anyg:
            lam0 = cfg[CFG_FLOOR] * scale + mem[0] * scale
            df = np.empty(nfree)
            lam, _, _, _, ok = safeguarded_step(hf, gf, lam0, cfg[CFG_SHIFT], df)
            if not ok:
                return False, lam
            scatter(idx, df, d)
    else:
        free_gradient(g, free, d)
    return True, lam


@njit(cache=True, nogil=True)
def descent(q, g, h, scale, has_limits, room_lo, room_hi, cfg, mem, d):
    """The method's direction with its memory, from the model's ``g``/``h``, into ``d``.

    As the Python tick's ``Controller._direction``: joints at their room's edge that the
    gradient pushes out are held; momentum's memory last.

    Returns:
        False on a numerical failure (``d`` is then not to be used).
    """
    n = q.shape[0]
    free = np.ones(n, dtype=np.bool_)
    if has_limits:
        for i in range(n):
            if held(q[i], g[i], room_lo[i], room_hi[i]):
                free[i] = False
    ok, _ = solve_free(g, h, scale, free, cfg, mem, d)
    if not ok:
        return False
    if int(cfg[CFG_METHOD]) == MOMENTUM and mem[1] > 0.0:
        for i in range(n):
            d[i] = cfg[CFG_BETA] * mem[2 + i] + d[i]
    for i in range(n):
        if not np.isfinite(d[i]):
            return False
    return True


@njit(cache=True, nogil=True)
def toward_route(q, cfg, target, d):
    """With ``cfg[CFG_ROUTE]``, ``d = waypoint - q`` (the waypoint is in ``target``).

    Returns:
        Whether the tick follows a route (``d`` is then its displacement target).
    """
    if cfg[CFG_ROUTE] <= 0.0:
        return False
    for k in range(q.shape[0]):
        d[k] = target[k] - q[k]
    return True


@njit(cache=True, nogil=True)
def obstacle_margin(cfg):
    """The clearance [m] the filter keeps from the obstacles' zones on this tick."""
    return cfg[CFG_ROUTE_MARGIN] if cfg[CFG_ROUTE] > 0.0 else 0.0


@njit(cache=True, nogil=True)
def threatened(brake, last_cut, moving):
    """As :func:`newtonapf.control.controller._threatened`, on blocker codes."""
    if brake == BLOCK_MOVING or last_cut == BLOCK_MOVING:
        return True
    if brake != BLOCK_BUDGET:
        return False
    for o in range(moving.shape[0]):
        if moving[o]:
            return True
    return False


@njit(cache=True, nogil=True)
def outside_room(track, nseg, room_lo, room_hi):
    """Whether the track leaves the joints' room (exact: each joint's extremes)."""
    n = track.shape[0]
    lo = np.empty(n)
    hi = np.empty(n)
    otg.extent(track, nseg, lo, hi)
    for k in range(n):
        if lo[k] < room_lo[k] or hi[k] > room_hi[k]:
            return True
    return False


@njit(cache=True, nogil=True)
def static_clear(cp, moving, d_all):
    """Every link's smallest static-obstacle clearance exceeds its possible motion."""
    n_l = cp.shape[0]
    m = cp.shape[1]
    for i in range(n_l):
        cs = np.inf
        for o in range(m):
            if not moving[o] and cp[i, o] < cs:
                cs = cp[i, o]
        if m > 0 and not cs > d_all[i]:
            return False
    return True


@njit(cache=True, nogil=True)
def moving_clear(cp, moving, d_tick, speeds, span):
    """Every moving-obstacle clearance exceeds the link's motion plus the obstacle's travel."""
    for i in range(cp.shape[0]):
        for o in range(cp.shape[1]):
            if moving[o] and not cp[i, o] > d_tick[i] + speeds[o] * span:
                return False
    return True


@njit(cache=True, nogil=True)
def self_clear(cs, bound):
    """Every self pair's clearance exceeds the change its relative motion could make."""
    for p in range(cs.shape[0]):
        if not cs[p] > bound[p]:
            return False
    return True


@njit(cache=True, nogil=True)
def time_to_contact(cp, cs, moving, in_tick, speeds, rate, self_rate):
    """As the reference's ``_time_to_contact``: (tau [s], blocker code)."""
    tau = np.inf
    blocker = BLOCK_OBSTACLE
    n_l = cp.shape[0]
    m = cp.shape[1]
    any_static = False
    for o in range(m):
        if not moving[o]:
            any_static = True
    if n_l and m and any_static:
        for i in range(n_l):
            if rate[i] > 0.0:
                c = np.inf
                for o in range(m):
                    if not moving[o] and cp[i, o] < c:
                        c = cp[i, o]
                x = c / rate[i]
                if x < tau:
                    tau = x
    if in_tick:
        best = np.inf
        for i in range(n_l):
            for o in range(m):
                if moving[o]:
                    r = rate[i] + speeds[o]
                    if r > 0.0:
                        x = cp[i, o] / r
                        if x < best:
                            best = x
        if best < tau:
            tau, blocker = best, BLOCK_MOVING
    best = np.inf
    for p in range(cs.shape[0]):
        if self_rate[p] > 0.0:
            x = cs[p] / self_rate[p]
            if x < best:
                best = x
    if best < tau:
        tau, blocker = best, BLOCK_SELF
    return tau, blocker


@njit(cache=True, nogil=True)
def inside(cp, cs, moving, in_tick):
    """As the reference's ``_inside``: the kind of pair inside its zone (or BLOCK_NONE)."""
    for p in range(cs.shape[0]):
        if cs[p] <= 0.0:
            return BLOCK_SELF
    for i in range(cp.shape[0]):
        for o in range(cp.shape[1]):
            if not moving[o] and cp[i, o] <= 0.0:
                return BLOCK_OBSTACLE
    if in_tick:
        for i in range(cp.shape[0]):
            for o in range(cp.shape[1]):
                if moving[o] and cp[i, o] <= 0.0:
                    return BLOCK_MOVING
    return BLOCK_NONE


@njit(cache=True, nogil=True)
def newton_boost_update(mem, halvings):
    """:meth:`NewtonDirection.accepted`'s Levenberg-Marquardt update of ``mem[0]``."""
    if halvings > 0:
        mem[0] = max(4.0 * mem[0], 1e-4)
    elif mem[0] > 1e-8:
        mem[0] = mem[0] / 4.0
    else:
        mem[0] = 0.0


@njit(cache=True, nogil=True)
def accepted(cfg, mem, dq, halvings):
    """The direction's memory after an accepted tick (the displacement target ``dq``)."""
    method = int(cfg[CFG_METHOD])
    if method == NEWTON:
        newton_boost_update(mem, halvings)
    elif method == MOMENTUM:
        mem[1] = 1.0
        for k in range(dq.shape[0]):
            mem[2 + k] = dq[k]


@njit(cache=True, nogil=True)
def failed(cfg, mem):
    """The direction's memory after a tick with no accepted step."""
    method = int(cfg[CFG_METHOD])
    if method == NEWTON:
        newton_boost_update(mem, 1)
    elif method == MOMENTUM:
        mem[1] = 0.0


@njit(cache=True, nogil=True)
def adopt(q, cmd, p1, v1, a1):
    """The command after the tick: ``cmd`` (3, nq) rows q, qd, qdd."""
    for k in range(q.shape[0]):
        cmd[0, k] += p1[k] - q[k]
        cmd[1, k] = v1[k]
        cmd[2, k] = a1[k]


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [filter_solve, time_to_contact]
