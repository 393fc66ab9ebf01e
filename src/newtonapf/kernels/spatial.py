"""Compiled evaluation, model and step check of a serial spatial robot.

The robot is a serial chain of revolute joints (a :class:`~newtonapf.kinematics.
pinocchio_robot.PinocchioRobot` whose joint j's parent is joint j - 1: the iiwa14, the
Panda, :func:`~newtonapf.kinematics.chain.spatial_chain`). Its forward kinematics is
compiled from the model's joint placements and axes, as pinocchio computes it:
``T_world_j = T_world_(j-1) * placement_j * Rot(axis_j, q_j)``.

Flat view of the problem (:class:`newtonapf.kernels.spatial_problem.SpatialKernel`):

- ``jp`` (nq, 12): each joint's placement in its parent, rotation (row-major) then
  translation [m]; ``jax`` (nq, 4): its local axis and kind (0, 1, 2 for x, y, z,
  3 for an unaligned axis);
- ``caps`` (L, 7): each capsule's axis ends in its joint's frame [m] and radius [m];
  ``capj`` (L,): the joint carrying it (-1 for the fixed base);
- ``eep`` (12,): the goal frame's placement in its joint;
- ``lim`` (2, nq): joint limits [rad];
- ``obst`` (M, W) and ``hull`` (K, 4): the obstacles (spheres, capsules, half-spaces,
  boxes, convex meshes) as :mod:`newtonapf.kernels.layout` packs them, measured by
  :mod:`newtonapf.kernels.obstacles`;
- ``pairs``, ``fkind``, ``fpar``, ``flim``: as in :mod:`newtonapf.kernels.planar`;
- ``sc`` (24,): see the ``SC_*`` indices (``k_ori = 0``: no orientation goal);
- ``reach`` (nq, L), ``after`` (nq, nq), ``support`` (nq, L): the robot's motion-bound
  tables (:meth:`PinocchioRobot.motion_bound`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import barrier as kb
from newtonapf.kernels import layout as lay
from newtonapf.kernels.geometry import segment_segment
from newtonapf.kernels.obstacles import obstacle_distance, obstacle_rho
from newtonapf.kernels.planar import LIMITS, OBSTACLE, SELF, joint_fraction, pair_clearances
from newtonapf.kernels.suffix import (
    spatial_angular_hessian,
    spatial_pairs_hessian,
    spatial_points_hessian,
)

(SC_K_ATT, SC_GX, SC_GY, SC_GZ, SC_RHO0, SC_SELF_RHO0, SC_REACH, SC_SELF_REACH,
 SC_HAS_LIMITS, SC_JOINT_RHO0, SC_JOINT_POLE, SC_EE_JOINT, SC_EE_MOVED, SC_K_ORI) = range(14)
SC_R_GOAL = 14
"""``sc[14:23]``: the orientation goal ``R_world_goal``, row-major (with ``k_ori > 0``)."""
SC_AFTER_SERIAL = 23
"""``sc[23] > 0``: ``after[k, m] = 1`` exactly for ``m > k`` (a serial chain), so the
motion bound's growth terms are suffix sums, O(nq L) instead of O(nq^2 L)."""

@njit(cache=True, nogil=True)
def forward(q, jp, jax, caps, capj, eep, rot, org, axes, seg_a, seg_b, ee):
    """Forward kinematics at ``q`` into the given arrays.

    Fills ``rot`` (nq, 3, 3) and ``org`` (nq, 3) each joint's world pose, ``axes``
    (nq, 3) its world axis, ``seg_a``/``seg_b`` (L, 3) the capsule axes [m] and ``ee``
    (12,) the goal frame's world rotation (row-major) and position [m].
    """
    n = q.shape[0]
    rq = np.empty((3, 3))
    rl = np.empty((3, 3))
    for j in range(n):
        c = np.cos(q[j])
        s = np.sin(q[j])
        kind = int(jax[j, 3])
        if kind == 0:
            rq[0, 0], rq[0, 1], rq[0, 2] = 1.0, 0.0, 0.0
            rq[1, 0], rq[1, 1], rq[1, 2] = 0.0, c, -s
            rq[2, 0], rq[2, 1], rq[2, 2] = 0.0, s, c
        elif kind == 1:
            rq[0, 0], rq[0, 1], rq[0, 2] = c, 0.0, s
            rq[1, 0], rq[1, 1], rq[1, 2] = 0.0, 1.0, 0.0
            rq[2, 0], rq[2, 1], rq[2, 2] = -s, 0.0, c
        elif kind == 2:
            rq[0, 0], rq[0, 1], rq[0, 2] = c, -s, 0.0
            rq[1, 0], rq[1, 1], rq[1, 2] = s, c, 0.0
            rq[2, 0], rq[2, 1], rq[2, 2] = 0.0, 0.0, 1.0
        else:
            # Rodrigues: c I + s [a]x + (1 - c) a a^T.
            ax, ay, az = jax[j, 0], jax[j, 1], jax[j, 2]
            t = 1.0 - c
            rq[0, 0] = c + t * ax * ax
            rq[0, 1] = t * ax * ay - s * az
            rq[0, 2] = t * ax * az + s * ay
            rq[1, 0] = t * ax * ay + s * az
            rq[1, 1] = c + t * ay * ay
            rq[1, 2] = t * ay * az - s * ax
            rq[2, 0] = t * ax * az - s * ay
            rq[2, 1] = t * ay * az + s * ax
            rq[2, 2] = c + t * az * az
        # Local transform: placement rotation times the joint rotation.
        for a in range(3):
            for b in range(3):
                rl[a, b] = (jp[j, 3 * a] * rq[0, b] + jp[j, 3 * a + 1] * rq[1, b]
                            + jp[j, 3 * a + 2] * rq[2, b])
        if j == 0:
            for a in range(3):
                for b in range(3):
                    rot[0, a, b] = rl[a, b]
                org[0, a] = jp[0, 9 + a]
        else:
            for a in range(3):
                for b in range(3):
                    rot[j, a, b] = (rot[j - 1, a, 0] * rl[0, b] + rot[j - 1, a, 1] * rl[1, b]
                                    + rot[j - 1, a, 2] * rl[2, b])
                org[j, a] = (rot[j - 1, a, 0] * jp[j, 9] + rot[j - 1, a, 1] * jp[j, 10]
                             + rot[j - 1, a, 2] * jp[j, 11]) + org[j - 1, a]
        for a in range(3):
            axes[j, a] = (rot[j, a, 0] * jax[j, 0] + rot[j, a, 1] * jax[j, 1]
                          + rot[j, a, 2] * jax[j, 2])
    for i in range(caps.shape[0]):
        j = capj[i]
        for a in range(3):
            if j < 0:
                seg_a[i, a] = caps[i, a]
                seg_b[i, a] = caps[i, 3 + a]
            else:
                seg_a[i, a] = (rot[j, a, 0] * caps[i, 0] + rot[j, a, 1] * caps[i, 1]
                               + rot[j, a, 2] * caps[i, 2]) + org[j, a]
                seg_b[i, a] = (rot[j, a, 0] * caps[i, 3] + rot[j, a, 1] * caps[i, 4]
                               + rot[j, a, 2] * caps[i, 5]) + org[j, a]
    je = int(eep[12])
    for a in range(3):
        if je < 0:
            for b in range(3):
                ee[3 * a + b] = eep[3 * a + b]
            ee[9 + a] = eep[9 + a]
        else:
            for b in range(3):
                ee[3 * a + b] = (rot[je, a, 0] * eep[b] + rot[je, a, 1] * eep[3 + b]
                                 + rot[je, a, 2] * eep[6 + b])
            ee[9 + a] = (rot[je, a, 0] * eep[9] + rot[je, a, 1] * eep[10]
                         + rot[je, a, 2] * eep[11]) + org[je, a]


@njit(cache=True, nogil=True)
def clearances(q, seg_a, seg_b, caps, obst, hull, pairs, lim, sc, orho, srho,
               margins) -> bool:
    """Every distance at a configuration whose capsule axes are known; whether it is safe.

    Fills ``orho`` (L, M) [m] (boxes and meshes: exact within ``max(reach, margin)``,
    else the bounding-sphere lower bound), ``srho`` (P,) [m] (exact within the self
    reach, else the bounding-sphere lower bound) and ``margins`` (nq,) [rad] (with
    limits only).
    """
    n_l = seg_a.shape[0]
    m = obst.shape[0]
    rho0 = sc[SC_RHO0]
    reach_o = sc[SC_REACH]
    safe = True
    flags = obst.shape[1] > lay.ALLOWED
    for i in range(n_l):
        for o in range(m):
            if flags and obst[o, lay.ALLOWED + i] != 0.0:
                orho[i, o] = np.inf  # an allowed pair: see newtonapf.kernels.layout
                continue
            r = obstacle_rho(obst, hull, o, seg_a[i, 0], seg_a[i, 1], seg_a[i, 2],
                             seg_b[i, 0], seg_b[i, 1], seg_b[i, 2], caps[i, 6], reach_o)
            orho[i, o] = r
            if not r - rho0 > 0.0:
                safe = False
    reach = sc[SC_SELF_REACH]
    srho0 = sc[SC_SELF_RHO0]
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        li = 0.0
        lj = 0.0
        mi2 = 0.0
        mj2 = 0.0
        mij = 0.0
        for a in range(3):
            di = seg_b[i, a] - seg_a[i, a]
            dj = seg_b[j, a] - seg_a[j, a]
            li += di * di
            lj += dj * dj
            mi = 0.5 * (seg_a[i, a] + seg_b[i, a])
            mj = 0.5 * (seg_a[j, a] + seg_b[j, a])
            mi2 += mi * mi
            mj2 += mj * mj
            mij += mi * mj
        bound = (0.5 * np.sqrt(li) + caps[i, 6]) + (0.5 * np.sqrt(lj) + caps[j, 6])
        lower = np.sqrt(max(mi2 + mj2 - 2.0 * mij, 0.0)) - bound
        if lower < reach:
            s_, t_ = segment_segment(seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0],
                                     seg_b[i, 1], seg_b[i, 2], seg_a[j, 0], seg_a[j, 1],
                                     seg_a[j, 2], seg_b[j, 0], seg_b[j, 1], seg_b[j, 2])
            acc = 0.0
            for a in range(3):
                x = ((seg_a[i, a] + s_ * (seg_b[i, a] - seg_a[i, a]))
                     - (seg_a[j, a] + t_ * (seg_b[j, a] - seg_a[j, a])))
                acc += x * x
            lower = np.sqrt(acc) - caps[i, 6] - caps[j, 6]
        srho[p] = lower
        if not lower - srho0 > 0.0:
            safe = False
    if sc[SC_HAS_LIMITS] > 0.0:
        pole = sc[SC_JOINT_POLE] > 0.0
        jr0 = sc[SC_JOINT_RHO0]
        for k in range(q.shape[0]):
            mk = min(q[k] - lim[0, k], lim[1, k] - q[k])
            margins[k] = mk
            if pole:
                if not mk > jr0:
                    safe = False
            elif not mk >= 0.0:
                safe = False
    return safe


@njit(cache=True, nogil=True)
def orientation_error(ee, sc, e):
    """The orientation error ``e = log3(R_world_ee R_goal^T)`` (3,) [rad], into e.

    The branches of :func:`newtonapf.fields.orientation.log3`, in the same order.
    """
    r = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            r[a, b] = (ee[3 * a] * sc[SC_R_GOAL + 3 * b] + ee[3 * a + 1] * sc[SC_R_GOAL + 3 * b + 1]
                       + ee[3 * a + 2] * sc[SC_R_GOAL + 3 * b + 2])
    c = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    v0 = 0.5 * (r[2, 1] - r[1, 2])
    v1 = 0.5 * (r[0, 2] - r[2, 0])
    v2 = 0.5 * (r[1, 0] - r[0, 1])
    s = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    theta = np.arctan2(s, c)
    if theta < 1e-6:
        f = 1.0 + theta * theta / 6.0
        e[0], e[1], e[2] = v0 * f, v1 * f, v2 * f
        return
    if c > 0.0:
        f = theta / s
        e[0], e[1], e[2] = v0 * f, v1 * f, v2 * f
        return
    k = 0
    best = -np.inf
    for i in range(3):
        d = r[i, i] - c
        if d > best:
            best = d
            k = i
    a0 = 0.5 * (r[0, k] + r[k, 0]) - (c if k == 0 else 0.0)
    a1 = 0.5 * (r[1, k] + r[k, 1]) - (c if k == 1 else 0.0)
    a2 = 0.5 * (r[2, k] + r[k, 2]) - (c if k == 2 else 0.0)
    nrm = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    a0, a1, a2 = a0 / nrm, a1 / nrm, a2 / nrm
    sign = 1.0 if a0 * v0 + a1 * v1 + a2 * v2 >= 0.0 else -1.0
    e[0], e[1], e[2] = sign * theta * a0, sign * theta * a1, sign * theta * a2


@njit(cache=True, nogil=True)
def evaluate(q, want_value, jp, jax, caps, capj, eep, lim, obst, hull, pairs, fkind, fpar,
             flim, sc):
    """Everything :meth:`Problem.evaluate` returns, as fresh arrays.

    Returns:
        t_world: (nq + 1, 4, 4) world pose of the universe and every joint.
        org, axes: (nq, 3) joint world origins [m] and axes.
        seg_a, seg_b: (L, 3) capsule axes [m].
        ee: (12,) goal frame rotation (row-major) and position [m].
        p_ee, r_ee: (3,) and (3, 3) the same, as fresh arrays.
        orho, srho: (L, M) and (P,) distances [m].
        clear_pairs, clear_self, margins: the clearance arrays [m], [m], [rad].
        links: (L,) each capsule's minimum obstacle clearance [m].
        minimum: smallest metric clearance [m].
        value: total potential [J] (inf unsafe, 0 when not wanted).
        nrows: task rows K of the model here; -1 when q is not finite.
    """
    n = q.shape[0]
    n_l = caps.shape[0]
    m = obst.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    axes = np.empty((n, 3))
    seg_a = np.empty((n_l, 3))
    seg_b = np.empty((n_l, 3))
    ee = np.empty(12)
    forward(q, jp, jax, caps, capj, eep, rot, org, axes, seg_a, seg_b, ee)
    orho = np.empty((n_l, m))
    srho = np.empty(pairs.shape[0])
    margins = np.empty(n if sc[SC_HAS_LIMITS] > 0.0 else 0)
    safe = clearances(q, seg_a, seg_b, caps, obst, hull, pairs, lim, sc, orho, srho, margins)
    clear_pairs = orho - sc[SC_RHO0]
    clear_self = srho - sc[SC_SELF_RHO0]
    # The state's public arrays: every joint's world pose (universe first) and the goal frame.
    t_world = np.zeros((n + 1, 4, 4))
    for a in range(4):
        t_world[0, a, a] = 1.0
    for j in range(n):
        for a in range(3):
            for b in range(3):
                t_world[j + 1, a, b] = rot[j, a, b]
            t_world[j + 1, a, 3] = org[j, a]
        t_world[j + 1, 3, 3] = 1.0
    p_ee = ee[9:].copy()
    r_ee = ee[:9].copy().reshape(3, 3)
    links = np.full(n_l, np.inf)
    minimum = np.inf
    for i in range(n_l):
        for o in range(m):
            links[i] = min(links[i], clear_pairs[i, o])
        minimum = min(minimum, links[i])
    for p in range(srho.shape[0]):
        minimum = min(minimum, clear_self[p])
    u = 0.0
    if not safe:
        u = np.inf
    elif want_value:
        ex = ee[9] - sc[SC_GX]
        ey = ee[10] - sc[SC_GY]
        ez = ee[11] - sc[SC_GZ]
        u = 0.5 * sc[SC_K_ATT] * (ex * ex + ey * ey + ez * ez)
        if sc[SC_K_ORI] > 0.0:
            e = np.empty(3)
            orientation_error(ee, sc, e)
            u += 0.5 * sc[SC_K_ORI] * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        for f in range(fkind.shape[0]):
            b = fpar[f]
            if fkind[f] == OBSTACLE:
                for i in range(n_l):
                    for o in range(m):
                        if orho[i, o] < b[2]:
                            u += kb.value(b, orho[i, o])
            elif fkind[f] == SELF:
                for p in range(srho.shape[0]):
                    if srho[p] < b[2]:
                        u += kb.value(b, srho[p])
            else:
                for k in range(n):
                    u += kb.value(b, q[k] - flim[f, 0, k])
                for k in range(n):
                    u += kb.value(b, flim[f, 1, k] - q[k])
    npts, npair, nlim = count_terms(q, orho, srho, fkind, fpar, flim, sc)
    nrows = 3 * npts + (3 if sc[SC_K_ORI] > 0.0 else 0) + 3 * npair + nlim
    for k in range(n):
        if not np.isfinite(q[k]):
            nrows = -1  # the caller refuses the configuration
    return (t_world, org, axes, seg_a, seg_b, ee, p_ee, r_ee, orho, srho, clear_pairs,
            clear_self, margins, links, minimum, u, nrows)


@njit(cache=True, nogil=True)
def _add_point(axes, org, moved, px, py, pz, gx, gy, gz, h, sign, g, rows, drows, r,
               want_rows):
    """Add ``sign J^T grad`` to g and ``sign J``, ``sign h J`` to rows r .. r + 2.

    J column k = a_k x (p - o_k) for the ``moved`` leading joints; h is (3, 3).
    """
    for k in range(moved):
        rx, ry, rz = px - org[k, 0], py - org[k, 1], pz - org[k, 2]
        jx = axes[k, 1] * rz - axes[k, 2] * ry
        jy = axes[k, 2] * rx - axes[k, 0] * rz
        jz = axes[k, 0] * ry - axes[k, 1] * rx
        g[k] += sign * (jx * gx + jy * gy + jz * gz)
        if want_rows:
            rows[r, k] += sign * jx
            rows[r + 1, k] += sign * jy
            rows[r + 2, k] += sign * jz
            for a in range(3):
                drows[r + a, k] += sign * (h[a, 0] * jx + h[a, 1] * jy + h[a, 2] * jz)


@njit(cache=True, nogil=True)
def _distance_hessian(du, d2u, nx, ny, nz, kappa, h):
    """``u'' n n^T + u' kappa (I - n n^T)`` into h (3, 3)."""
    tang = du * kappa
    w = d2u - tang
    nv = (nx, ny, nz)
    for a in range(3):
        for b in range(3):
            h[a, b] = w * nv[a] * nv[b]
        h[a, a] += tang


@njit(cache=True, nogil=True)
def count_terms(q, orho, srho, fkind, fpar, flim, sc):
    """(points, self pairs, limit rows) active in the model; the goal is one point."""
    n = q.shape[0]
    n_l = orho.shape[0]
    m = orho.shape[1]
    npts = 1
    npair = 0
    nlim = 0
    for f in range(fkind.shape[0]):
        b = fpar[f]
        if fkind[f] == OBSTACLE:
            for i in range(n_l):
                for o in range(m):
                    if orho[i, o] < b[2]:
                        npts += 1
        elif fkind[f] == SELF:
            for p in range(srho.shape[0]):
                if srho[p] < sc[SC_SELF_REACH]:
                    npair += 1
        else:
            for j in range(n):
                if q[j] - flim[f, 0, j] < b[2]:
                    nlim += 1
                if flim[f, 1, j] - q[j] < b[2]:
                    nlim += 1
    return npts, npair, nlim


@njit(cache=True, nogil=True)
def model_rows(q, org, axes, seg_a, seg_b, ee, orho, srho, want_hessian, want_rows, rows,
               drows, caps, capj, obst, hull, pairs, fkind, fpar, flim, sc):
    """The gradient and H (suffix sums) at an evaluated configuration; B, D B into rows.

    ``rows``/``drows`` are zeros (K, nq) from the caller (K from :func:`evaluate`), or
    (0, nq) without the Hessian; with ``want_rows`` False they are left alone (the
    fused iteration's safeguarded step needs H only).

    Returns:
        value [J], g (nq,), h (nq, nq) or (0, 0), scale.
    """
    n = q.shape[0]
    n_l = seg_a.shape[0]
    m = obst.shape[0]
    k_ori = sc[SC_K_ORI]
    nori = 3 if k_ori > 0.0 else 0
    npts, npair, nlim = count_terms(q, orho, srho, fkind, fpar, flim, sc)
    g = np.zeros(n)
    pm = np.empty(npts, dtype=np.int64)
    pp = np.empty((npts, 3))
    ph = np.empty((npts, 3, 3))
    ma = np.empty(npair, dtype=np.int64)
    mb = np.empty(npair, dtype=np.int64)
    pa = np.empty((npair, 3))
    pb = np.empty((npair, 3))
    sh = np.empty((npair, 3, 3))
    lj = np.empty(nlim, dtype=np.int64)
    ld = np.empty(nlim)
    k_att = sc[SC_K_ATT]
    ex = ee[9] - sc[SC_GX]
    ey = ee[10] - sc[SC_GY]
    ez = ee[11] - sc[SC_GZ]
    value = 0.5 * k_att * (ex * ex + ey * ey + ez * ez)
    moved_ee = int(sc[SC_EE_MOVED])
    h = np.zeros((3, 3))
    for a in range(3):
        h[a, a] = k_att
    _add_point(axes, org, moved_ee, ee[9], ee[10], ee[11], k_att * ex, k_att * ey, k_att * ez,
               h, 1.0, g, rows, drows, 0, want_rows)
    pm[0] = moved_ee
    pp[0, 0], pp[0, 1], pp[0, 2] = ee[9], ee[10], ee[11]
    ph[0] = h
    scale = 0.0
    for k in range(moved_ee):
        rx, ry, rz = ee[9] - org[k, 0], ee[10] - org[k, 1], ee[11] - org[k, 2]
        jx = axes[k, 1] * rz - axes[k, 2] * ry
        jy = axes[k, 2] * rx - axes[k, 0] * rz
        jz = axes[k, 0] * ry - axes[k, 1] * rx
        scale += k_att * (jx * jx + jy * jy + jz * jz)
    r = 3
    if nori:
        # The goal frame's rotation: task Jacobian J_w (columns a_k), gradient k_ori e,
        # Hessian k_ori I (Gauss-Newton), as OrientationAttraction.terms.
        e = np.empty(3)
        orientation_error(ee, sc, e)
        value += 0.5 * k_ori * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        for k in range(moved_ee):
            g[k] += k_ori * (axes[k, 0] * e[0] + axes[k, 1] * e[1] + axes[k, 2] * e[2])
            scale += k_ori * (axes[k, 0] ** 2 + axes[k, 1] ** 2 + axes[k, 2] ** 2)
            if want_rows:
                for a in range(3):
                    rows[r + a, k] = axes[k, a]
                    drows[r + a, k] = k_ori * axes[k, a]
        r += 3 if want_rows else 0
    ip = 1
    iq = 0
    il = 0
    for f in range(fkind.shape[0]):
        b = fpar[f]
        kind = fkind[f]
        if kind == OBSTACLE:
            for i in range(n_l):
                for o in range(m):
                    rho = orho[i, o]
                    if not rho < b[2]:
                        continue
                    _, px, py, pz, nx, ny, nz, kappa, _, _, _ = obstacle_distance(
                        obst, hull, o, seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0],
                        seg_b[i, 1], seg_b[i, 2], caps[i, 6])
                    u, du, d2u = kb.derivatives(b, rho)
                    value += u
                    _distance_hessian(du, d2u, nx, ny, nz, kappa, h)
                    mv = capj[i] + 1
                    _add_point(axes, org, mv, px, py, pz, du * nx, du * ny, du * nz, h, 1.0,
                               g, rows, drows, r, want_rows)
                    r += 3 if want_rows else 0
                    pm[ip] = mv
                    pp[ip, 0], pp[ip, 1], pp[ip, 2] = px, py, pz
                    ph[ip] = h
                    ip += 1
        elif kind == SELF:
            for p in range(pairs.shape[0]):
                rho = srho[p]
                if not rho < sc[SC_SELF_REACH]:
                    continue
                i = pairs[p, 0]
                j = pairs[p, 1]
                s_, t_ = segment_segment(seg_a[i, 0], seg_a[i, 1], seg_a[i, 2], seg_b[i, 0],
                                         seg_b[i, 1], seg_b[i, 2], seg_a[j, 0], seg_a[j, 1],
                                         seg_a[j, 2], seg_b[j, 0], seg_b[j, 1], seg_b[j, 2])
                p1x = seg_a[i, 0] + s_ * (seg_b[i, 0] - seg_a[i, 0])
                p1y = seg_a[i, 1] + s_ * (seg_b[i, 1] - seg_a[i, 1])
                p1z = seg_a[i, 2] + s_ * (seg_b[i, 2] - seg_a[i, 2])
                p2x = seg_a[j, 0] + t_ * (seg_b[j, 0] - seg_a[j, 0])
                p2y = seg_a[j, 1] + t_ * (seg_b[j, 1] - seg_a[j, 1])
                p2z = seg_a[j, 2] + t_ * (seg_b[j, 2] - seg_a[j, 2])
                dx, dy, dz = p1x - p2x, p1y - p2y, p1z - p2z
                s = max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-300)
                u, du, d2u = kb.derivatives(b, rho)
                value += u
                nx, ny, nz = dx / s, dy / s, dz / s
                _distance_hessian(du, d2u, nx, ny, nz, 1.0 / s, h)
                _add_point(axes, org, capj[i] + 1, p1x, p1y, p1z, du * nx, du * ny, du * nz,
                           h, 1.0, g, rows, drows, r, want_rows)
                _add_point(axes, org, capj[j] + 1, p2x, p2y, p2z, du * nx, du * ny, du * nz,
                           h, -1.0, g, rows, drows, r, want_rows)
                r += 3 if want_rows else 0
                ma[iq] = capj[i] + 1
                mb[iq] = capj[j] + 1
                pa[iq, 0], pa[iq, 1], pa[iq, 2] = p1x, p1y, p1z
                pb[iq, 0], pb[iq, 1], pb[iq, 2] = p2x, p2y, p2z
                sh[iq] = h
                iq += 1
        elif kind == LIMITS:
            for side in range(2):
                for j in range(n):
                    mj = q[j] - flim[f, 0, j] if side == 0 else flim[f, 1, j] - q[j]
                    if not mj < b[2]:
                        continue
                    sign = 1.0 if side == 0 else -1.0
                    u, du, d2u = kb.derivatives(b, mj)
                    value += u
                    g[j] += sign * du
                    lj[il] = j
                    ld[il] = d2u
                    il += 1
                    if want_rows:
                        rows[r, j] = sign
                        drows[r, j] = d2u * sign
                        r += 1
    if want_hessian:
        hh = np.zeros((n, n))
        spatial_points_hessian(axes, org, pm, pp, ph, hh)
        if nori:
            om = np.full(1, moved_ee, dtype=np.int64)
            oh = np.zeros((1, 3, 3))
            for a in range(3):
                oh[0, a, a] = k_ori
            spatial_angular_hessian(axes, om, oh, hh)
        if npair:
            spatial_pairs_hessian(axes, org, ma, pa, mb, pb, sh, hh)
        for k in range(nlim):
            hh[lj[k], lj[k]] += ld[k]
        for a in range(n):
            for c in range(a + 1, n):
                v = 0.5 * (hh[a, c] + hh[c, a])
                hh[a, c] = v
                hh[c, a] = v
    else:
        hh = np.zeros((0, 0))
    return value, g, hh, scale if scale > 0.0 else 1.0


@njit(cache=True, nogil=True)
def model(q, org, axes, seg_a, seg_b, ee, orho, srho, want_hessian, rows, drows, caps, capj,
          obst, hull, pairs, fkind, fpar, flim, sc):
    """:func:`model_rows` with the task rows exactly when the Hessian is wanted.

    Returns:
        value [J], g (nq,), h (nq, nq) or (0, 0), scale.
    """
    return model_rows(q, org, axes, seg_a, seg_b, ee, orho, srho, want_hessian, want_hessian,
                      rows, drows, caps, capj, obst, hull, pairs, fkind, fpar, flim, sc)


@njit(cache=True, nogil=True)
def motion_bound(dq, org, axes, seg_a, seg_b, reach, after, support, out, with_state,
                 serial=False):
    """:meth:`PinocchioRobot.motion_bound` into out (L,); from the state if asked.

    With ``serial``, ``after`` is the strict upper triangle of ones and the growth term
    ``sum_(m > k) |dq_m| R_mi`` is a suffix sum.
    """
    n = dq.shape[0]
    n_l = seg_a.shape[0]
    a = np.abs(dq)
    grow_s = np.zeros(n + 1)
    for i in range(n_l):
        acc = 0.0
        for k in range(n):
            acc += a[k] * reach[k, i]
        out[i] = acc
    if not with_state:
        return
    for i in range(n_l):
        tight = 0.0
        if serial:
            for k in range(n - 1, -1, -1):
                grow_s[k] = grow_s[k + 1] + (a[k + 1] * reach[k + 1, i] if k + 1 < n else 0.0)
        for k in range(n):
            if support[k, i] == 0.0 or a[k] == 0.0:
                continue
            da = 0.0
            for end in range(2):
                rr = 0.0
                al = 0.0
                for c in range(3):
                    p = seg_a[i, c] if end == 0 else seg_b[i, c]
                    x = p - org[k, c]
                    rr += x * x
                    al += x * axes[k, c]
                da = max(da, np.sqrt(max(rr - al * al, 0.0)))
            if serial:
                grow = grow_s[k]
            else:
                grow = 0.0
                for mm in range(n):
                    grow += after[k, mm] * a[mm] * reach[mm, i]
            tight += a[k] * (da + grow) * support[k, i]
        out[i] = min(out[i], tight)


@njit(cache=True, nogil=True)
def _time_to_contact(links, self_clear, pairs, bound):
    tau = np.inf
    for i in range(links.shape[0]):
        if bound[i] > 0.0:
            tau = min(tau, links[i] / bound[i])
    for p in range(self_clear.shape[0]):
        rel = bound[pairs[p, 0]] + bound[pairs[p, 1]]
        if rel > 0.0:
            tau = min(tau, self_clear[p] / rel)
    return tau


@njit(cache=True, nogil=True)
def scratch(n, n_l, m, npairs, limits):
    """Fresh arrays for :func:`forward` and :func:`clearances` to fill.

    For ``n`` joints, ``n_l`` capsules, ``m`` obstacles and ``npairs`` self pairs;
    ``margins`` has ``n`` entries with ``limits``, else none.

    Returns:
        ``(rot, org, axes, seg_a, seg_b, ee, orho, srho, margins)``, shaped as those
        functions fill them.
    """
    return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n_l, 3)),
            np.empty((n_l, 3)), np.empty(12), np.empty((n_l, m)), np.empty(npairs),
            np.empty(n if limits else 0))


@njit(cache=True, nogil=True)
def step_check(q0, dq, max_evals, org0, axes0, seg_a0, seg_b0, links0, self0, jp, jax, caps,
               capj, eep, lim, obst, hull, pairs, sc, reach, after, support):
    """Conservative advancement of :func:`newtonapf.solver.safety.step_is_safe`.

    Returns:
        clear: False when proved unsafe or out of budget; True when clear up to the end
            point (which the caller evaluates).
        evals: Distance queries made.
    """
    n = q0.shape[0]
    n_l = caps.shape[0]
    if sc[SC_HAS_LIMITS] > 0.0 and joint_fraction(lim[0], lim[1], q0, dq) < 1.0:
        return False, 0
    bound = np.empty(n_l)
    serial = sc[SC_AFTER_SERIAL] > 0.0
    motion_bound(dq, org0, axes0, seg_a0, seg_b0, reach, after, support, bound, False)
    if _time_to_contact(links0, self0, pairs, bound) < 1.0:
        motion_bound(dq, org0, axes0, seg_a0, seg_b0, reach, after, support, bound, True,
                     serial)
    links = links0.copy()
    self_clear = self0.copy()
    rot, org, axes, seg_a, seg_b, ee, orho, srho, margins = scratch(
        n, n_l, obst.shape[0], pairs.shape[0], sc[SC_HAS_LIMITS] > 0.0)
    rest = np.empty(n_l)
    q = np.empty(n)
    step = np.empty(n)
    t = 0.0
    evals = 0
    while True:
        tau = _time_to_contact(links, self_clear, pairs, bound)
        if t + tau >= 1.0:
            break
        if tau <= 1e-9 or evals >= max_evals:
            return False, evals
        t += tau
        for k in range(n):
            q[k] = q0[k] + t * dq[k]
        forward(q, jp, jax, caps, capj, eep, rot, org, axes, seg_a, seg_b, ee)
        safe = clearances(q, seg_a, seg_b, caps, obst, hull, pairs, lim, sc, orho, srho,
                          margins)
        evals += 1
        if not safe:
            return False, evals
        pair_clearances(orho, srho, sc[SC_RHO0], sc[SC_SELF_RHO0], links, self_clear)
        for k in range(n):
            step[k] = (1.0 - t) * dq[k]
        motion_bound(step, org, axes, seg_a, seg_b, reach, after, support, rest, True, serial)
        for i in range(n_l):
            bound[i] = min(bound[i], rest[i] / (1.0 - t))
    return True, evals
