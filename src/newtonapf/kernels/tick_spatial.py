"""The controller's tick for a serial spatial robot, in one compiled call.

:func:`tick` is :func:`newtonapf.kernels.tick_planar.tick` for the arrays of
:class:`newtonapf.kernels.spatial_problem.SpatialKernel` (every obstacle kind of
:mod:`newtonapf.kernels.layout`): the same stages, decisions and numbers as the Python
tick of :class:`newtonapf.control.Controller`, its reference. The prediction rows are
those of moving spheres (as the reference's); other moving obstacles get hard rows with
their velocity.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import layout as lay
from newtonapf.kernels import otg
from newtonapf.kernels import spatial as ks
from newtonapf.kernels import tick_common as tc
from newtonapf.kernels.geometry import segment_segment
from newtonapf.kernels.obstacles import obstacle_distance


@njit(cache=True, nogil=True)
def _row(org, axes, capj, link, px, py, pz, nx, ny, nz, out):
    """Add ``n^T J_p`` (nq,) of a point p on capsule ``link`` to ``out``.

    Column k is ``w_k x (p - o_k)`` for the joints up to the capsule's own.
    """
    for k in range(capj[link] + 1):
        rx, ry, rz = px - org[k, 0], py - org[k, 1], pz - org[k, 2]
        jx = axes[k, 1] * rz - axes[k, 2] * ry
        jy = axes[k, 2] * rx - axes[k, 0] * rz
        jz = axes[k, 0] * ry - axes[k, 1] * rx
        out[k] += nx * jx + ny * jy + nz * jz


@njit(cache=True, nogil=True)
def _self_points(seg_a, seg_b, i, j):
    """(p1, p2, s): the closest points of capsules i and j's axes and their distance."""
    s_, t_ = segment_segment(seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0], seg_b[i, 1],
                             seg_b[i, 2], seg_a[j, 0], seg_a[j, 1], seg_a[j, 2], seg_b[j, 0],
                             seg_b[j, 1], seg_b[j, 2])
    p1 = np.empty(3)
    p2 = np.empty(3)
    acc = 0.0
    for a in range(3):
        p1[a] = seg_a[i, a] + s_ * (seg_b[i, a] - seg_a[i, a])
        p2[a] = seg_a[j, a] + t_ * (seg_b[j, a] - seg_a[j, a])
        x = p1[a] - p2[a]
        acc += x * x
    return p1, p2, np.sqrt(acc)


@njit(cache=True, nogil=True)
def _hard_rows(org, axes, seg_a, seg_b, capj, caps, orho, srho, obst, hull, pairs, vel, sc,
               gamma, margin, omargin, rows, b):
    """The filter's hard rows into ``rows``/``b``; returns their count.

    ``margin`` [m]: the clearance kept from a self pair's zone
    (:data:`newtonapf.control.filter.SELF_MARGIN`); ``omargin`` [m]: from an obstacle's
    (:func:`~newtonapf.kernels.tick_common.obstacle_margin`).
    """
    n = org.shape[0]
    n_l = seg_a.shape[0]
    m = obst.shape[0]
    reach, rho0 = sc[ks.SC_REACH], sc[ks.SC_RHO0]
    r = 0
    row = np.zeros(n)
    for i in range(n_l):
        for o in range(m):
            if orho[i, o] < reach:
                (_, px, py, pz, nx, ny, nz, _, _, _, _) = obstacle_distance(
                    obst, hull, o, seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0],
                    seg_b[i, 1], seg_b[i, 2], caps[i, 6])
                row[:] = 0.0
                _row(org, axes, capj, i, px, py, pz, nx, ny, nz, row)
                rows[r, :] = row
                b[r] = (nx * vel[o, 0] + ny * vel[o, 1] + nz * vel[o, 2]
                        - gamma * (orho[i, o] - rho0 - omargin))
                r += 1
    sreach, srho0 = sc[ks.SC_SELF_REACH], sc[ks.SC_SELF_RHO0]
    for p in range(pairs.shape[0]):
        if srho[p] < sreach:
            i, j = pairs[p, 0], pairs[p, 1]
            p1, p2, s = _self_points(seg_a, seg_b, i, j)
            safe = max(s, 1e-300)
            nx, ny, nz = (p1[0] - p2[0]) / safe, (p1[1] - p2[1]) / safe, (p1[2] - p2[2]) / safe
            row[:] = 0.0
            _row(org, axes, capj, i, p1[0], p1[1], p1[2], nx, ny, nz, row)
            _row(org, axes, capj, j, p2[0], p2[1], p2[2], -nx, -ny, -nz, row)
            rows[r, :] = row
            b[r] = -gamma * (srho[p] - srho0 - margin)
            r += 1
    return r


@njit(cache=True, nogil=True)
def _across(u, lvec):
    """As the reference's ``_across``: a unit vector normal to the sweep axis ``u`` (3,)."""
    norm = max(np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]), 1e-300)
    ux, uy, uz = u[0] / norm, u[1] / norm, u[2] / norm
    d = lvec[0] * ux + lvec[1] * uy + lvec[2] * uz
    cx, cy, cz = lvec[0] - d * ux, lvec[1] - d * uy, lvec[2] - d * uz
    if np.sqrt(cx * cx + cy * cy + cz * cz) < 1e-9:
        ab = (abs(ux), abs(uy), abs(uz))
        k = 0
        if ab[1] < ab[k]:
            k = 1
        if ab[2] < ab[k]:
            k = 2
        bx = 1.0 if k == 0 else 0.0
        by = 1.0 if k == 1 else 0.0
        bz = 1.0 if k == 2 else 0.0
        d = bx * ux + by * uy + bz * uz
        cx, cy, cz = bx - d * ux, by - d * uy, bz - d * uz
    nrm = np.sqrt(cx * cx + cy * cy + cz * cz)
    return cx / nrm, cy / nrm, cz / nrm


@njit(cache=True, nogil=True)
def _sweep_segment(org, axes, seg_a, seg_b, capj, caps, rho0, sweep_reach, gamma, a0, a1,
                   radius, vel_o, rows, b, r, obst, o):
    """Soft rows of every capsule near one segment of sphere ``o``'s predicted path.

    Capsules allowed to touch it (``obst``'s flags, see :data:`lay.ALLOWED`) get none.
    """
    n = org.shape[0]
    row = np.zeros(n)
    u = np.empty(3)
    lvec = np.empty(3)
    flags = obst.shape[1] > lay.ALLOWED
    for i in range(seg_a.shape[0]):
        if flags and obst[o, lay.ALLOWED + i] != 0.0:
            continue
        s_, t_ = segment_segment(seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0],
                                 seg_b[i, 1], seg_b[i, 2], a0[0], a0[1], a0[2], a1[0], a1[1],
                                 a1[2])
        p = np.empty(3)
        acc = 0.0
        for a in range(3):
            p[a] = seg_a[i, a] + s_ * (seg_b[i, a] - seg_a[i, a])
            x = p[a] - (a0[a] + t_ * (a1[a] - a0[a]))
            u[a] = x
            acc += x * x
        dist = np.sqrt(acc)
        h = dist - caps[i, 6] - radius - rho0
        if not h < sweep_reach - rho0:
            continue
        if dist < 1e-9:
            for a in range(3):
                lvec[a] = seg_b[i, a] - seg_a[i, a]
                u[a] = a1[a] - a0[a]
            nx, ny, nz = _across(u, lvec)
        else:
            sd = max(dist, 1e-12)
            nx, ny, nz = u[0] / sd, u[1] / sd, u[2] / sd
        row[:] = 0.0
        _row(org, axes, capj, i, p[0], p[1], p[2], nx, ny, nz, row)
        rows[r, :] = row
        b[r] = nx * vel_o[0] + ny * vel_o[1] + nz * vel_o[2] - gamma * h
        r += 1
    return r


@njit(cache=True, nogil=True)
def _soft_rows(org, axes, seg_a, seg_b, capj, caps, obst, vel, forecast, has_forecast, sc,
               cfg, rows, b, r):
    """The filter's prediction rows (moving spheres' swept paths) after row ``r``."""
    gamma, horizon = cfg[tc.CFG_GAMMA], cfg[tc.CFG_HORIZON]
    rho0, sreach = sc[ks.SC_RHO0], cfg[tc.CFG_SWEEP_REACH]
    a0 = np.empty(3)
    a1 = np.empty(3)
    for o in range(obst.shape[0]):
        if int(obst[o, lay.KIND]) != lay.SPHERE:
            continue
        v = vel[o]
        if not np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) > 0.0:
            continue
        radius = obst[o, lay.R_SPHERE]
        if has_forecast[o]:
            for k in range(forecast.shape[1] - 1):
                for a in range(3):
                    a0[a] = forecast[o, k, a]
                    a1[a] = forecast[o, k + 1, a]
                r = _sweep_segment(org, axes, seg_a, seg_b, capj, caps, rho0, sreach, gamma,
                                   a0, a1, radius, v, rows, b, r, obst, o)
        else:
            for a in range(3):
                a0[a] = obst[o, lay.P + a]
                a1[a] = obst[o, lay.P + a] + v[a] * horizon
            r = _sweep_segment(org, axes, seg_a, seg_b, capj, caps, rho0, sreach, gamma, a0,
                               a1, radius, v, rows, b, r, obst, o)
    return r


@njit(cache=True, nogil=True)
def _recovery(q, org, axes, seg_a, seg_b, capj, caps, orho, srho, obst, hull, pairs, lim, sc,
              margin, d):
    """As :func:`newtonapf.control.recovery.recovery_direction`, into ``d``."""
    n = q.shape[0]
    d[:] = 0.0
    reach, thr = sc[ks.SC_REACH], sc[ks.SC_RHO0] + margin
    for i in range(seg_a.shape[0]):
        for o in range(obst.shape[0]):
            if orho[i, o] < reach and thr - orho[i, o] >= 0.0:
                (_, px, py, pz, nx, ny, nz, _, _, _, _) = obstacle_distance(
                    obst, hull, o, seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0],
                    seg_b[i, 1], seg_b[i, 2], caps[i, 6])
                w = thr - orho[i, o] + tc.RECOVERY_FLOOR
                _row(org, axes, capj, i, px, py, pz, w * nx, w * ny, w * nz, d)
    sreach, sthr = sc[ks.SC_SELF_REACH], sc[ks.SC_SELF_RHO0] + margin
    for p in range(pairs.shape[0]):
        if srho[p] < sreach and sthr - srho[p] >= 0.0:
            i, j = pairs[p, 0], pairs[p, 1]
            p1, p2, s = _self_points(seg_a, seg_b, i, j)
            safe = max(s, 1e-300)
            w = sthr - srho[p] + tc.RECOVERY_FLOOR
            nx, ny, nz = (w * (p1[0] - p2[0]) / safe, w * (p1[1] - p2[1]) / safe,
                          w * (p1[2] - p2[2]) / safe)
            _row(org, axes, capj, i, p1[0], p1[1], p1[2], nx, ny, nz, d)
            _row(org, axes, capj, j, p2[0], p2[1], p2[2], -nx, -ny, -nz, d)
    if sc[ks.SC_HAS_LIMITS] > 0.0:
        pole = sc[ks.SC_JOINT_RHO0]
        for k in range(n):
            low = (lim[0, k] + pole + margin) - q[k]
            high = q[k] - (lim[1, k] - pole - margin)
            if low >= 0.0:
                d[k] += low + tc.RECOVERY_FLOOR
            if high >= 0.0:
                d[k] -= high + tc.RECOVERY_FLOOR


@njit(cache=True, nogil=True)
def _direction(q, org, axes, seg_a, seg_b, ee, orho, srho, nrows, caps, capj, obst, hull,
               pairs, fkind, fpar, flim, sc, cfg, mem, d, room_lo, room_hi):
    """The method's raw direction with its memory into ``d``; False on a numerical failure."""
    n = q.shape[0]
    method = int(cfg[tc.CFG_METHOD])
    want_h = method == tc.NEWTON
    k = nrows if want_h else 0
    rows = np.zeros((k, n))
    drows = np.zeros((k, n))
    _, g, h, scale = ks.model(q, org, axes, seg_a, seg_b, ee, orho, srho, want_h, rows, drows,
                              caps, capj, obst, hull, pairs, fkind, fpar, flim, sc)
    for i in range(n):
        if not np.isfinite(g[i]):
            return False
    return tc.descent(q, g, h, scale, sc[ks.SC_HAS_LIMITS] > 0.0, room_lo, room_hi, cfg, mem, d)


@njit(cache=True, nogil=True)
def _translate(obst, obst_t, vel, moving, span):
    """``obst_t``: the obstacles moved by ``span`` [s] of their velocities."""
    for o in range(obst.shape[0]):
        if not moving[o]:
            continue
        kind = int(obst[o, lay.KIND])
        for a in range(3):
            dx = span * vel[o, a]
            obst_t[o, lay.P + a] = obst[o, lay.P + a] + dx
            if kind == lay.CAPSULE:
                obst_t[o, lay.Q + a] = obst[o, lay.Q + a] + dx
            elif kind == lay.BOX or kind == lay.MESH:
                obst_t[o, lay.BSC + a] = obst[o, lay.BSC + a] + dx


@njit(cache=True, nogil=True)
def _check(q0, org0, axes0, seg_a0, seg_b0, cp0, cs0, track, nseg, t_tick, t_rest, moving,
           speeds, vel, obst, hull, jp, jax, caps, capj, eep, lim, pairs, sc, room_lo,
           room_hi, has_room, reach, after, support, rel_tab, max_evals):
    """As :meth:`newtonapf.control.check.TrackChecker.check`: (safe, evals, blocker)."""
    n = q0.shape[0]
    n_l = caps.shape[0]
    m = obst.shape[0]
    if has_room and tc.outside_room(track, nseg, room_lo, room_hi):
        return False, 0, tc.BLOCK_LIMIT
    any_moving = False
    for o in range(m):
        if moving[o]:
            any_moving = True
    serial = sc[ks.SC_AFTER_SERIAL] > 0.0
    s_all = np.empty(n)
    s_tick = np.empty(n)
    peak = np.empty(n)
    d_all = np.empty(n_l)
    d_tick = np.empty(n_l)
    rate = np.empty(n_l)
    npair = pairs.shape[0]
    srel = np.empty(npair)
    q = np.empty(n)
    rot = np.empty((n, 3, 3))
    org = org0.copy()
    axes = axes0.copy()
    seg_a = seg_a0.copy()
    seg_b = seg_b0.copy()
    ee = np.empty(12)
    cp = cp0.copy()
    cs = cs0.copy()
    obst_t = obst.copy()
    orho = np.empty((n_l, m))
    srho = np.empty(npair)
    margins = np.empty(n if sc[ks.SC_HAS_LIMITS] > 0.0 else 0)
    rho0, srho0 = sc[ks.SC_RHO0], sc[ks.SC_SELF_RHO0]
    t = 0.0
    evals = 0
    while True:
        otg.variation(track, nseg, t, np.inf, s_all)
        ks.motion_bound(s_all, org, axes, seg_a, seg_b, reach, after, support, d_all, True,
                        serial)
        in_tick = any_moving and t < t_tick
        for p in range(npair):
            acc = 0.0
            for k in range(n):
                acc += s_all[k] * rel_tab[k, p]
            srel[p] = acc
        ok = tc.static_clear(cp, moving, d_all) and tc.self_clear(cs, srel)
        if ok and in_tick:
            otg.variation(track, nseg, t, t_tick, s_tick)
            ks.motion_bound(s_tick, org, axes, seg_a, seg_b, reach, after, support, d_tick,
                            True, serial)
            ok = tc.moving_clear(cp, moving, d_tick, speeds, t_tick - t)
        if ok:
            return True, evals, tc.BLOCK_NONE
        otg.peak_speed(track, nseg, t, peak)
        for i in range(n_l):
            acc = 0.0
            for k in range(n):
                acc += peak[k] * reach[k, i]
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
            _translate(obst, obst_t, vel, moving, t if t < t_tick else t_tick)
        ks.forward(q, jp, jax, caps, capj, eep, rot, org, axes, seg_a, seg_b, ee)
        ks.clearances(q, seg_a, seg_b, caps, obst_t, hull, pairs, lim, sc, orho, srho, margins)
        evals += 1
        for i in range(n_l):
            for o in range(m):
                cp[i, o] = orho[i, o] - rho0
        for p in range(npair):
            cs[p] = srho[p] - srho0
        blocker = tc.inside(cp, cs, moving, any_moving and t < t_tick)
        if blocker != tc.BLOCK_NONE:
            return False, evals, blocker


@njit(cache=True, nogil=True)
def tick(q, jp, jax, caps, capj, eep, lim, obst, hull, pairs, fkind, fpar, flim, sc, reach,
         after, support, vel, forecast, has_forecast, cfg, vmax, amax, jmax, room_lo, room_hi,
         has_room, rel_tab, cmd, mem, lam, nlam, target, info):
    """One control tick; fills ``cmd`` (3, nq), ``mem``, ``lam``/``nlam``, ``target``, ``info``.

    Args:
        q: (nq,) measured configuration [rad].
        jp: (nq, 12) joint placements.
        jax: (nq, 4) joint axes and kinds.
        caps: (L, 7) capsules in their joints' frames [m].
        capj: (L,) each capsule's joint (-1: the base).
        eep: (13,) the goal frame's placement and joint.
        lim: (2, nq) joint limits [rad].
        obst: (M, W) the packed obstacles (:mod:`newtonapf.kernels.layout`).
        hull: (K, 4) the hull table.
        pairs: (P, 2) self pairs.
        fkind: (F,) field kinds.
        fpar: (F, 4) packed barriers.
        flim: (F, 2, nq) joint-limit fields' limits [rad].
        sc: The problem's scalars (:mod:`newtonapf.kernels.spatial`).
        reach: (nq, L) the motion bound's configuration-free reach table.
        after: (nq, nq) its "joint m moves after joint k" table.
        support: (nq, L) its "joint k moves capsule i" table.
        vel: (M, 3) obstacle velocities [m/s].
        forecast: (M, K, 3) known future reference points over the horizon [m].
        has_forecast: (M,) which obstacles' forecast is used.
        cfg: (:data:`~newtonapf.kernels.tick_common.CFG_SIZE`,) the controller's settings.
        vmax: (nq,) joint speed limits [rad/s].
        amax: (nq,) joint acceleration limits [rad/s^2].
        jmax: (nq,) joint jerk limits [rad/s^3].
        room_lo: (nq,) lowest position a track may reach [rad].
        room_hi: (nq,) highest position a track may reach [rad].
        has_room: Whether the robot has joint limits.
        rel_tab: (nq, P) self pairs' relative reach table.
        cmd: (3, nq) the command state (q, qd, qdd), advanced in place.
        mem: (nq + 2,) the direction's memory, updated.
        lam: (cap,) the filter's multipliers.
        nlam: (1,) int64, how many multipliers ``lam`` holds.
        target: (nq,) filled with the target velocity the generator tracked [rad/s];
            given the route's waypoint [rad] when ``cfg`` says the tick follows one.
        info: (6,) filled with kind, cuts, checks, infeasible, hard rows, soft rows.

    Returns:
        The evaluation at ``q``, as :func:`newtonapf.kernels.spatial.evaluate` returns it.
    """
    n = q.shape[0]
    m = obst.shape[0]
    n_l = caps.shape[0]
    ev = ks.evaluate(q, True, jp, jax, caps, capj, eep, lim, obst, hull, pairs, fkind, fpar,
                     flim, sc)
    (_, org, axes, seg_a, seg_b, ee, _, _, orho, srho, cp, cs, _, _, _, u, nrows) = ev
    dt = cfg[tc.CFG_DT]
    speeds = np.empty(m)
    moving = np.empty(m, dtype=np.bool_)
    for o in range(m):
        speeds[o] = np.sqrt(vel[o, 0] ** 2 + vel[o, 1] ** 2 + vel[o, 2] ** 2)
        moving[o] = speeds[o] > 0.0
    p1, v1, a1 = np.empty(n), np.empty(n), np.empty(n)
    info[:] = 0.0
    d = np.empty(n)
    if not np.isfinite(u):
        tc.failed(cfg, mem)
        _recovery(q, org, axes, seg_a, seg_b, capj, caps, orho, srho, obst, hull, pairs, lim,
                  sc, 0.0, d)
        tc.full_speed(d, vmax, target)
        otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
        tc.adopt(q, cmd, p1, v1, a1)
        info[0] = tc.RECOVERY
        return ev
    if not tc.toward_route(q, cfg, target, d) and not _direction(
            q, org, axes, seg_a, seg_b, ee, orho, srho, nrows, caps, capj, obst, hull, pairs,
            fkind, fpar, flim, sc, cfg, mem, d, room_lo, room_hi):
        tc.failed(cfg, mem)
        target[:] = 0.0
        otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
        tc.adopt(q, cmd, p1, v1, a1)
        info[0] = tc.FAILURE
        return ev
    nominal = np.empty(n)
    tmp = np.empty(n)
    for k in range(n):
        tmp[k] = cfg[tc.CFG_GAIN] * d[k]
    tc.scale_to_limits(tmp, vmax, nominal)
    lo, hi = np.empty(n), np.empty(n)
    tc.target_box(q, room_lo, room_hi, has_room, vmax, amax, jmax, lo, hi)
    if cfg[tc.CFG_FILTER] > 0.0:
        cap = n_l * m + pairs.shape[0] + max(m * n_l * max(forecast.shape[1] - 1, 1), 1)
        rows = np.zeros((cap, n))
        b = np.empty(cap)
        nhard = _hard_rows(org, axes, seg_a, seg_b, capj, caps, orho, srho, obst, hull, pairs,
                           vel, sc, cfg[tc.CFG_GAMMA], cfg[tc.CFG_SELF_MARGIN],
                           tc.obstacle_margin(cfg), rows, b)
        nrow = nhard
        if cfg[tc.CFG_HORIZON] > 0.0:
            nrow = _soft_rows(org, axes, seg_a, seg_b, capj, caps, obst, vel, forecast,
                              has_forecast, sc, cfg, rows, b, nhard)
        infeasible, kh, kso = tc.filter_solve(nominal, vmax, lo, hi, rows, b, nrow, nhard,
                                              cfg, lam, nlam, target)
        info[3] = 1.0 if infeasible else 0.0
        info[4] = kh
        info[5] = kso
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
        safe, evals, blocker = _check(q, org, axes, seg_a, seg_b, cp, cs, track, nseg, dt,
                                      t_rest, moving, speeds, vel, obst, hull, jp, jax, caps,
                                      capj, eep, lim, pairs, sc, room_lo, room_hi, has_room,
                                      reach, after, support, rel_tab, max_evals)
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
            return ev
    tc.failed(cfg, mem)
    trial[:] = 0.0
    t_rest = otg.build_track(q, cmd[1], cmd[2], trial, amax, jmax, dt, track, nseg, p1, v1,
                             a1)
    safe, evals, brake = _check(q, org, axes, seg_a, seg_b, cp, cs, track, nseg, dt, t_rest,
                                moving, speeds, vel, obst, hull, jp, jax, caps, capj, eep,
                                lim, pairs, sc, room_lo, room_hi, has_room, reach, after,
                                support, rel_tab, max_evals)
    checks += evals
    info[1] = len(tc.CUTS)
    info[2] = checks
    if not safe and tc.threatened(brake, blocker, moving):
        top = 0.0
        for o in range(m):
            if speeds[o] > top:
                top = speeds[o]
        _recovery(q, org, axes, seg_a, seg_b, capj, caps, orho, srho, obst, hull, pairs, lim,
                  sc, 4.0 * top * dt + 1e-4, d)
        tc.full_speed(d, vmax, target)
        otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
        tc.adopt(q, cmd, p1, v1, a1)
        info[0] = tc.EVADE
        return ev
    target[:] = 0.0
    otg.step(q, cmd[1], cmd[2], target, amax, jmax, dt, p1, v1, a1)
    tc.adopt(q, cmd, p1, v1, a1)
    info[0] = tc.SAFE_STOP
    return ev


def kernels() -> list:
    """The njit functions of this module (for the compile notice)."""
    return [tick]
