"""The controller's tick for a planar chain among circles, in one compiled call.

:func:`tick` runs the tick of docs/control.md (sense, law, filter, limits, check, with
the cut-back, safe stop, evade and recovery paths) on the packed arrays of
:class:`newtonapf.kernels.planar_problem.PlanarKernel`, step for step as the Python
tick of :class:`newtonapf.control.Controller` (which stays as the reference): the
same evaluation, model and Newton direction kernels, the same rows, QP, generator and
advancement. The tests hold the two to the same commands.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import otg
from newtonapf.kernels import planar as kp
from newtonapf.kernels import tick_common as tc
from newtonapf.kernels.geometry import project_point, segment_segment


@njit(cache=True, nogil=True)
def _row(joints, link, px, py, nx, ny, out):
    """``n^T J_p`` (nq,) of a point p on ``link``: column k is ``z x (p - o_k)`` for k <= link."""
    n = out.shape[0]
    for k in range(n):
        if k <= link:
            out[k] += nx * (-(py - joints[k, 1])) + ny * (px - joints[k, 0])


@njit(cache=True, nogil=True)
def _obstacle_point(joints, i, obst, o):
    """(px, py, nx, ny, rho_axis) of link i's point closest to circle o's centre."""
    ax, ay = joints[i, 0], joints[i, 1]
    bx, by = joints[i + 1, 0], joints[i + 1, 1]
    cx, cy = obst[o, 0], obst[o, 1]
    t = project_point(ax, ay, 0.0, bx, by, 0.0, cx, cy, 0.0)
    px = ax + t * (bx - ax)
    py = ay + t * (by - ay)
    dx, dy = px - cx, py - cy
    s = np.sqrt(dx * dx + dy * dy)
    safe = max(s, 1e-300)
    return px, py, dx / safe, dy / safe


@njit(cache=True, nogil=True)
def _self_points(joints, i, j):
    """(p1x, p1y, p2x, p2y, s) closest points of links i and j, and their distance."""
    ax, ay = joints[i, 0], joints[i, 1]
    bx, by = joints[i + 1, 0], joints[i + 1, 1]
    cx, cy = joints[j, 0], joints[j, 1]
    ex, ey = joints[j + 1, 0], joints[j + 1, 1]
    s, t = segment_segment(ax, ay, 0.0, bx, by, 0.0, cx, cy, 0.0, ex, ey, 0.0)
    p1x, p1y = ax + s * (bx - ax), ay + s * (by - ay)
    p2x, p2y = cx + t * (ex - cx), cy + t * (ey - cy)
    dx, dy = p1x - p2x, p1y - p2y
    return p1x, p1y, p2x, p2y, np.sqrt(dx * dx + dy * dy)


@njit(cache=True, nogil=True)
def _hard_rows(joints, orho, srho, obst, pairs, vel, chain, sc, gamma, margin, omargin, rows,
               b):
    """The filter's hard rows into ``rows``/``b``; returns their count.

    ``margin`` [m]: the clearance kept from a self pair's zone
    (:data:`newtonapf.control.filter.SELF_MARGIN`); ``omargin`` [m]: from an obstacle's
    (:func:`~newtonapf.kernels.tick_common.obstacle_margin`).
    """
    n = joints.shape[0] - 1
    m = obst.shape[0]
    reach, rho0 = sc[kp.REACH], sc[kp.RHO0]
    r = 0
    row = np.zeros(n)
    for i in range(n):
        for o in range(m):
            if orho[i, o] < reach:
                px, py, nx, ny = _obstacle_point(joints, i, obst, o)
                row[:] = 0.0
                _row(joints, i, px, py, nx, ny, row)
                rows[r, :] = row
                b[r] = nx * vel[o, 0] + ny * vel[o, 1] - gamma * (orho[i, o] - rho0 - omargin)
                r += 1
    sreach, srho0 = sc[kp.SELF_REACH], sc[kp.SELF_RHO0]
    for p in range(pairs.shape[0]):
        if srho[p] < sreach:
            i, j = pairs[p, 0], pairs[p, 1]
            p1x, p1y, p2x, p2y, s = _self_points(joints, i, j)
            safe = max(s, 1e-300)
            nx, ny = (p1x - p2x) / safe, (p1y - p2y) / safe
            row[:] = 0.0
            _row(joints, i, p1x, p1y, nx, ny, row)
            _row(joints, j, p2x, p2y, -nx, -ny, row)
            rows[r, :] = row
            b[r] = -gamma * (srho[p] - srho0 - margin)
            r += 1
    return r


@njit(cache=True, nogil=True)
def _across(ux, uy, lx, ly):
    """As the reference's ``_across`` in 2-D: a unit normal to the sweep axis ``u``."""
    norm = max(np.sqrt(ux * ux + uy * uy), 1e-300)
    ux, uy = ux / norm, uy / norm
    d = lx * ux + ly * uy
    cx, cy = lx - d * ux, ly - d * uy
    if np.sqrt(cx * cx + cy * cy) < 1e-9:
        if abs(ux) <= abs(uy):
            bx, by = 1.0, 0.0
        else:
            bx, by = 0.0, 1.0
        d = bx * ux + by * uy
        cx, cy = bx - d * ux, by - d * uy
    nrm = np.sqrt(cx * cx + cy * cy)
    return cx / nrm, cy / nrm


@njit(cache=True, nogil=True)
def _sweep_segment(joints, chain, rho0, sweep_reach, gamma, a0x, a0y, a1x, a1y, radius,
                   vx, vy, rows, b, r, obst, o):
    """Soft rows of every link near one segment of circle ``o``'s predicted path.

    Links allowed to touch it (``obst``'s flags, see :data:`kp.ALLOWED`) get none.
    """
    n = joints.shape[0] - 1
    row = np.zeros(n)
    flags = obst.shape[1] > kp.ALLOWED
    for i in range(n):
        if flags and obst[o, kp.ALLOWED + i] != 0.0:
            continue
        ax, ay = joints[i, 0], joints[i, 1]
        bx, by = joints[i + 1, 0], joints[i + 1, 1]
        s, t = segment_segment(ax, ay, 0.0, bx, by, 0.0, a0x, a0y, 0.0, a1x, a1y, 0.0)
        px, py = ax + s * (bx - ax), ay + s * (by - ay)
        ox, oy = a0x + t * (a1x - a0x), a0y + t * (a1y - a0y)
        dx, dy = px - ox, py - oy
        dist = np.sqrt(dx * dx + dy * dy)
        h = dist - chain[1, i] - radius - rho0
        if not h < sweep_reach - rho0:
            continue
        if dist < 1e-9:
            nx, ny = _across(a1x - a0x, a1y - a0y, bx - ax, by - ay)
        else:
            sd = max(dist, 1e-12)
            nx, ny = dx / sd, dy / sd
        row[:] = 0.0
        _row(joints, i, px, py, nx, ny, row)
        rows[r, :] = row
        b[r] = nx * vx + ny * vy - gamma * h
        r += 1
    return r


@njit(cache=True, nogil=True)
def _soft_rows(joints, obst, vel, forecast, has_forecast, chain, sc, cfg, rows, b, r):
    """The filter's prediction rows (moving circles' swept paths) after row ``r``."""
    gamma, horizon = cfg[tc.CFG_GAMMA], cfg[tc.CFG_HORIZON]
    rho0, sreach = sc[kp.RHO0], cfg[tc.CFG_SWEEP_REACH]
    for o in range(obst.shape[0]):
        vx, vy = vel[o, 0], vel[o, 1]
        if not np.sqrt(vx * vx + vy * vy) > 0.0:
            continue
        if has_forecast[o]:
            for k in range(forecast.shape[1] - 1):
                r = _sweep_segment(joints, chain, rho0, sreach, gamma, forecast[o, k, 0],
                                   forecast[o, k, 1], forecast[o, k + 1, 0],
                                   forecast[o, k + 1, 1], obst[o, 2], vx, vy, rows, b, r, obst, o)
        else:
            r = _sweep_segment(joints, chain, rho0, sreach, gamma, obst[o, 0], obst[o, 1],
                               obst[o, 0] + vx * horizon, obst[o, 1] + vy * horizon,
                               obst[o, 2], vx, vy, rows, b, r, obst, o)
    return r


@njit(cache=True, nogil=True)
def _recovery(q, joints, orho, srho, obst, pairs, chain, sc, margin, d):
    """As :func:`newtonapf.control.recovery.recovery_direction`, into ``d``."""
    n = q.shape[0]
    d[:] = 0.0
    reach, thr = sc[kp.REACH], sc[kp.RHO0] + margin
    for i in range(n):
        for o in range(obst.shape[0]):
            if orho[i, o] < reach and thr - orho[i, o] >= 0.0:
                px, py, nx, ny = _obstacle_point(joints, i, obst, o)
                w = thr - orho[i, o] + tc.RECOVERY_FLOOR
                _row(joints, i, px, py, w * nx, w * ny, d)
    sreach, sthr = sc[kp.SELF_REACH], sc[kp.SELF_RHO0] + margin
    for p in range(pairs.shape[0]):
        if srho[p] < sreach and sthr - srho[p] >= 0.0:
            i, j = pairs[p, 0], pairs[p, 1]
            p1x, p1y, p2x, p2y, s = _self_points(joints, i, j)
            safe = max(s, 1e-300)
            w = sthr - srho[p] + tc.RECOVERY_FLOOR
            nx, ny = w * (p1x - p2x) / safe, w * (p1y - p2y) / safe
            _row(joints, i, p1x, p1y, nx, ny, d)
            _row(joints, j, p2x, p2y, -nx, -ny, d)
    if sc[kp.HAS_LIMITS] > 0.0:
        pole = sc[kp.JOINT_RHO0]
        for k in range(n):
            low = (chain[2, k] + pole + margin) - q[k]
            high = q[k] - (chain[3, k] - pole - margin)
            if low >= 0.0:
                d[k] += low + tc.RECOVERY_FLOOR
            if high >= 0.0:
                d[k] -= high + tc.RECOVERY_FLOOR


@njit(cache=True, nogil=True)
def _direction(q, joints, orho, srho, nrows, chain, obst, pairs, fkind, fpar, flim, sc, cfg,
               mem, d, room_lo, room_hi):
    """The method's raw direction with its memory into ``d``; False on a numerical failure."""
    n = q.shape[0]
    method = int(cfg[tc.CFG_METHOD])
    want_h = method == tc.NEWTON
    k = nrows if want_h else 0
    rows = np.zeros((k, n))
    drows = np.zeros((k, n))
    _, g, h, scale = kp.model(q, joints, orho, srho, want_h, rows, drows, chain, obst, pairs,
                              fkind, fpar, flim, sc)
    for i in range(n):
        if not np.isfinite(g[i]):
            return False
    return tc.descent(q, g, h, scale, sc[kp.HAS_LIMITS] > 0.0, room_lo, room_hi, cfg, mem, d)


@njit(cache=True, nogil=True)
def _check(q0, joints0, cp0, cs0, track, nseg, t_tick, t_rest, moving, speeds, vel, obst,
           chain, base, cum, pairs, sc, room_lo, room_hi, has_room, reach_tab, rel_tab,
           max_evals):
    """As :meth:`newtonapf.control.check.TrackChecker.check`: (safe, evals, blocker)."""
    n = q0.shape[0]
    m = obst.shape[0]
    if has_room and tc.outside_room(track, nseg, room_lo, room_hi):
        return False, 0, tc.BLOCK_LIMIT
    any_moving = False
    for o in range(m):
        if moving[o]:
            any_moving = True
    s_all = np.empty(n)
    s_tick = np.empty(n)
    peak = np.empty(n)
    d_all = np.empty(n)
    d_tick = np.empty(n)
    rate = np.empty(n)
    npair = pairs.shape[0]
    srel = np.empty(npair)
    q = np.empty(n)
    joints = joints0.copy()
    cp = cp0.copy()
    cs = cs0.copy()
    obst_t = obst.copy()
    orho = np.empty((n, m))
    srho = np.empty(npair)
    margins = np.empty(n if sc[kp.HAS_LIMITS] > 0.0 else 0)
    rho0, srho0 = sc[kp.RHO0], sc[kp.SELF_RHO0]
    t = 0.0
    evals = 0
    while True:
        otg.variation(track, nseg, t, np.inf, s_all)
        kp.motion_bound(s_all, cum, joints, d_all)
        in_tick = any_moving and t < t_tick
        for p in range(npair):
            acc = 0.0
            for k in range(n):
                acc += s_all[k] * rel_tab[k, p]
            srel[p] = acc
        ok = tc.static_clear(cp, moving, d_all) and tc.self_clear(cs, srel)
        if ok and in_tick:
            otg.variation(track, nseg, t, t_tick, s_tick)
            kp.motion_bound(s_tick, cum, joints, d_tick)
            ok = tc.moving_clear(cp, moving, d_tick, speeds, t_tick - t)
        if ok:
            return True, evals, tc.BLOCK_NONE
        otg.peak_speed(track, nseg, t, peak)
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += peak[k] * reach_tab[k, i]
            rate[i] = acc
        for p in range(npair):
            acc = 0.0
            for k in range(n):
                acc += peak[k] * rel_tab[k, p]
            srel[p] = acc
        tau, blocker = tc.time_to_contact(cp, cs, moving, in_tick, speeds, rate, srel)
        if tau <= tc.MIN_ADVANCE:
            return False, evals, blocker
        if evals >= max_evals:
            return False, evals, tc.BLOCK_BUDGET
        t += tau
        if t >= t_rest:
            return True, evals, tc.BLOCK_NONE
        otg.sample(track, nseg, t, q)
        if any_moving:
            span = t if t < t_tick else t_tick
            for o in range(m):
                obst_t[o, 0] = obst[o, 0] + span * vel[o, 0]
                obst_t[o, 1] = obst[o, 1] + span * vel[o, 1]
        kp.clearances(q, chain, base, obst_t, pairs, sc, joints, orho, srho, margins)
        evals += 1
        for i in range(n):
            for o in range(m):
                cp[i, o] = orho[i, o] - rho0
        for p in range(npair):
            cs[p] = srho[p] - srho0
        blocker = tc.inside(cp, cs, moving, any_moving and t < t_tick)
        if blocker != tc.BLOCK_NONE:
            return False, evals, blocker


@njit(cache=True, nogil=True)
def tick(q, chain, base, cum, obst, pairs, fkind, fpar, flim, sc, vel, forecast,
         has_forecast, cfg, vmax, amax, jmax, room_lo, room_hi, has_room, reach_tab, rel_tab,
         cmd, mem, lam, nlam, target, info):
    """One control tick; fills ``cmd`` (3, nq), ``mem``, ``lam``/``nlam``, ``target``, ``info``.

    Args:
        q: (nq,) measured configuration [rad].
        chain: (4, N) the chain's packed lengths, radii and limits.
        base: (2,) joint 1 [m].
        cum: (N + 1,) cumulative link length [m].
        obst: (M, 3) circles [m].
        pairs: (P, 2) self pairs.
        fkind: (F,) field kinds.
        fpar: (F, 4) packed barriers.
        flim: (F, 2, N) joint-limit fields' limits [rad].
        sc: The problem's scalars (:mod:`newtonapf.kernels.planar`).
        vel: (M, 2) obstacle velocities [m/s].
        forecast: (M, K, 2) known future reference points over the horizon [m].
        has_forecast: (M,) which obstacles' forecast is used.
        cfg: (:data:`~newtonapf.kernels.tick_common.CFG_SIZE`,) the controller's settings.
        vmax: (nq,) joint speed limits [rad/s].
        amax: (nq,) joint acceleration limits [rad/s^2].
        jmax: (nq,) joint jerk limits [rad/s^3].
        room_lo: (nq,) lowest position a track may reach [rad].
        room_hi: (nq,) highest position a track may reach [rad].
        has_room: Whether the robot has joint limits.
        reach_tab: (nq, L) configuration-free reach table.
        rel_tab: (nq, P) self pairs' relative reach table.
        cmd: (3, nq) the command state (q, qd, qdd), advanced in place.
        mem: (nq + 2,) the direction's memory, updated.
        lam: (cap,) the filter's multipliers.
        nlam: (1,) int64, how many multipliers ``lam`` holds.
        target: (nq,) filled with the target velocity the generator tracked [rad/s];
            given the route's waypoint [rad] when ``cfg`` says the tick follows one.
        info: (6,) filled with kind, cuts, checks, infeasible, hard rows, soft rows.

    Returns:
        The evaluation at ``q``: joints, orho, srho, clear_pairs, clear_self, margins,
        links, minimum, value, nrows (as :func:`newtonapf.kernels.planar.evaluate`).
    """
    n = q.shape[0]
    m = obst.shape[0]
    (joints, orho, srho, cp, cs, margins, links, minimum, u, nrows) = kp.evaluate(
        q, True, chain, base, obst, pairs, fkind, fpar, flim, sc)
    dt = cfg[tc.CFG_DT]
    speeds = np.empty(m)
    moving = np.empty(m, dtype=np.bool_)
    for o in range(m):
        speeds[o] = np.sqrt(vel[o, 0] * vel[o, 0] + vel[o, 1] * vel[o, 1])
        moving[o] = speeds[o] > 0.0
    p1, v1, a1 = np.empty(n), np.empty(n), np.empty(n)
    info[:] = 0.0
    d = np.empty(n)
    if not np.isfinite(u):
        tc.failed(cfg, mem)
        _recovery(q, joints, orho, srho, obst, pairs, chain, sc, 0.0, d)
        tc.full_speed(d, vmax, target)
        otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
        tc.adopt(q, cmd, p1, v1, a1)
        info[0] = tc.RECOVERY
        return joints, orho, srho, cp, cs, margins, links, minimum, u, nrows
    if not tc.toward_route(q, cfg, target, d) and not _direction(
            q, joints, orho, srho, nrows, chain, obst, pairs, fkind, fpar, flim, sc, cfg, mem,
            d, room_lo, room_hi):
        tc.failed(cfg, mem)
        target[:] = 0.0
        otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
        tc.adopt(q, cmd, p1, v1, a1)
        info[0] = tc.FAILURE
        return joints, orho, srho, cp, cs, margins, links, minimum, u, nrows
    nominal = np.empty(n)
    tmp = np.empty(n)
    for k in range(n):
        tmp[k] = cfg[tc.CFG_GAIN] * d[k]
    tc.scale_to_limits(tmp, vmax, nominal)
    lo, hi = np.empty(n), np.empty(n)
    tc.target_box(q, room_lo, room_hi, has_room, vmax, amax, jmax, lo, hi)
    if cfg[tc.CFG_FILTER] > 0.0:
        cap = n * m + pairs.shape[0] + max(m * n * max(forecast.shape[1] - 1, 1), 1)
        rows = np.zeros((cap, n))
        b = np.empty(cap)
        nhard = _hard_rows(joints, orho, srho, obst, pairs, vel, chain, sc, cfg[tc.CFG_GAMMA],
                           cfg[tc.CFG_SELF_MARGIN], tc.obstacle_margin(cfg), rows, b)
        nrow = nhard
        if cfg[tc.CFG_HORIZON] > 0.0:
            nrow = _soft_rows(joints, obst, vel, forecast, has_forecast, chain, sc, cfg, rows,
                              b, nhard)
        infeasible, kh, ks = tc.filter_solve(nominal, vmax, lo, hi, rows, b, nrow, nhard, cfg,
                                             lam, nlam, target)
        info[3] = 1.0 if infeasible else 0.0
        info[4] = kh
        info[5] = ks
    else:
        for k in range(n):
            v = nominal[k]
            target[k] = lo[k] if v < lo[k] else (hi[k] if v > hi[k] else v)
    if has_room:
        otg.within_room(q, cmd[1], cmd[2], target, amax, jmax, dt, room_lo, room_hi,
                        tc.HOLD_GAP, target)
    track = np.zeros((n, otg.TRACK_ROWS, 5))
    nseg = np.zeros(n, dtype=np.int64)
    trial = np.empty(n)
    checks = 0
    blocker = tc.BLOCK_NONE
    max_evals = int(cfg[tc.CFG_MAX_EVALS])
    for cut in range(len(tc.CUTS)):
        s = tc.CUTS[cut]
        for k in range(n):
            trial[k] = s * target[k]
        t_rest = otg.build_track(q, cmd[1], cmd[2], trial, amax, jmax, dt, track, nseg, p1,
                                 v1, a1)
        safe, evals, blocker = _check(q, joints, cp, cs, track, nseg, dt, t_rest, moving,
                                      speeds, vel, obst, chain, base, cum, pairs, sc,
                                      room_lo, room_hi, has_room, reach_tab, rel_tab,
                                      max_evals)
        checks += evals
        if safe:
            for k in range(n):
                tmp[k] = s * d[k]
            tc.accepted(cfg, mem, tmp, cut)
            tc.adopt(q, cmd, p1, v1, a1)
            for k in range(n):
                target[k] = trial[k]
            info[0] = tc.NOMINAL if cut == 0 else tc.CUT
            info[1] = cut
            info[2] = checks
            return joints, orho, srho, cp, cs, margins, links, minimum, u, nrows
    tc.failed(cfg, mem)
    trial[:] = 0.0
    t_rest = otg.build_track(q, cmd[1], cmd[2], trial, amax, jmax, dt, track, nseg, p1, v1,
                             a1)
    safe, evals, brake = _check(q, joints, cp, cs, track, nseg, dt, t_rest, moving, speeds,
                                vel, obst, chain, base, cum, pairs, sc, room_lo, room_hi,
                                has_room, reach_tab, rel_tab, max_evals)
    checks += evals
    info[1] = len(tc.CUTS)
    info[2] = checks
    if not safe and tc.threatened(brake, blocker, moving):
        top = 0.0
        for o in range(m):
            if speeds[o] > top:
                top = speeds[o]
        _recovery(q, joints, orho, srho, obst, pairs, chain, sc, 4.0 * top * dt + 1e-4, d)
        tc.full_speed(d, vmax, target)
        otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
        tc.adopt(q, cmd, p1, v1, a1)
        info[0] = tc.EVADE
        return joints, orho, srho, cp, cs, margins, links, minimum, u, nrows
    target[:] = 0.0
    otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
    tc.adopt(q, cmd, p1, v1, a1)
    info[0] = tc.SAFE_STOP
    return joints, orho, srho, cp, cs, margins, links, minimum, u, nrows


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [tick]
