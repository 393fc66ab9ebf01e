"""Compiled evaluation, model and step check of a planar chain among circles.

Everything a planning iteration computes for a :class:`~newtonapf.kinematics.PlanarChain`
with :class:`~newtonapf.geometry.obstacles.Spheres` obstacles, in a few njit calls on
a flat struct-of-arrays view of the problem (:class:`PlanarData`):

- ``chain`` (4, N): link lengths [m], capsule radii [m], lower and upper joint limits
  [rad] (+-inf where none);
- ``base`` (2,): joint 1 [m]; ``cum`` (N + 1,): cumulative link length [m];
- ``obst`` (M, 3) or (M, 3 + N): circle centre x, y and radius [m], then, when wider,
  per link a flag at :data:`ALLOWED` + i: 1.0 where link i may touch the circle (an
  allowed pair, given an infinite distance; see
  :attr:`newtonapf.geometry.proximity.World.allowed`);
- ``pairs`` (P, 2): self-collision link pairs;
- ``fkind`` (F,), ``fpar`` (F, 4), ``flim`` (F, 2, N): the repulsion fields in the
  problem's order, kind (:data:`OBSTACLE`, :data:`SELF`, :data:`LIMITS`), packed
  barrier (:mod:`newtonapf.kernels.barrier`) and, for joint limits, the field's own
  limits [rad];
- ``sc`` (10,): ``k_att`` [J/m^2], goal x, y [m], rho0, self_rho0, reach, self_reach
  [m], whether the robot has limits, the joint-limit pole ``joint_rho0`` [rad] and
  whether there is one (a joint is then unsafe at or within it, else only outside its
  limits).

The semantics are the reference path's (:meth:`newtonapf.problem.Problem.evaluate` and
the fields' ``terms``): obstacle pairs are active below their field's rho1, self pairs
below the problem's self reach, limits below their rho1; self pairs whose
bounding-sphere lower bound is beyond the self reach keep that bound as their distance.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import barrier as kb
from newtonapf.kernels.geometry import project_point, segment_segment
from newtonapf.kernels.suffix import planar_pairs_hessian, planar_points_hessian

OBSTACLE, SELF, LIMITS = 0, 1, 2
ALLOWED = 3
"""First allowed-pair column of a wide ``obst`` table."""
(K_ATT, GOAL_X, GOAL_Y, RHO0, SELF_RHO0, REACH, SELF_REACH, HAS_LIMITS, JOINT_RHO0,
 JOINT_POLE) = range(10)


@njit(cache=True, nogil=True)
def forward(q: np.ndarray, chain: np.ndarray, base: np.ndarray, joints: np.ndarray) -> None:
    """Joint positions (N + 1, 2) [m] into ``joints``: ``o_(k+1) = o_k + l_k (cos, sin)``."""
    n = q.shape[0]
    angle = 0.0
    x = 0.0
    y = 0.0
    joints[0, 0] = base[0]
    joints[0, 1] = base[1]
    for k in range(n):
        angle += q[k]
        x += chain[0, k] * np.cos(angle)
        y += chain[0, k] * np.sin(angle)
        joints[k + 1, 0] = x + base[0]
        joints[k + 1, 1] = y + base[1]


@njit(cache=True, nogil=True)
def clearances(
    q: np.ndarray,
    chain: np.ndarray,
    base: np.ndarray,
    obst: np.ndarray,
    pairs: np.ndarray,
    sc: np.ndarray,
    joints: np.ndarray,
    orho: np.ndarray,
    srho: np.ndarray,
    margins: np.ndarray,
) -> bool:
    """Forward kinematics and every distance at ``q``; whether the configuration is safe.

    Fills ``joints`` (N + 1, 2), ``orho`` (N, M) link/circle surface distances [m],
    ``srho`` (P,) self-pair distances [m] (exact within the self reach, else the
    bounding-sphere lower bound) and ``margins`` (N,) distance to the nearer robot
    limit [rad] (left alone without limits). Safe means every obstacle pair beyond
    rho0, every self pair beyond self_rho0 and every joint inside its limits.
    """
    n = q.shape[0]
    forward(q, chain, base, joints)
    rho0 = sc[RHO0]
    safe = True
    m = obst.shape[0]
    flags = obst.shape[1] > ALLOWED
    for i in range(n):
        ax, ay = joints[i, 0], joints[i, 1]
        bx, by = joints[i + 1, 0], joints[i + 1, 1]
        for o in range(m):
            if flags and obst[o, ALLOWED + i] != 0.0:
                orho[i, o] = np.inf
                continue
            cx, cy = obst[o, 0], obst[o, 1]
            t = project_point(ax, ay, 0.0, bx, by, 0.0, cx, cy, 0.0)
            dx = ax + t * (bx - ax) - cx
            dy = ay + t * (by - ay) - cy
            r = np.sqrt(dx * dx + dy * dy) - chain[1, i] - obst[o, 2]
            orho[i, o] = r
            if not r - rho0 > 0.0:
                safe = False
    reach = sc[SELF_REACH]
    srho0 = sc[SELF_RHO0]
    # Bounding spheres of the links (the reference's broad phase, term for term): centre,
    # its squared norm and radius, once per link.
    mid = np.empty((n, 2))
    msq = np.empty(n)
    bnd = np.empty(n)
    for i in range(n):
        ax, ay = joints[i, 0], joints[i, 1]
        bx, by = joints[i + 1, 0], joints[i + 1, 1]
        mid[i, 0] = 0.5 * (ax + bx)
        mid[i, 1] = 0.5 * (ay + by)
        msq[i] = mid[i, 0] * mid[i, 0] + mid[i, 1] * mid[i, 1]
        bnd[i] = 0.5 * np.sqrt((bx - ax) ** 2 + (by - ay) ** 2) + chain[1, i]
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        d2 = msq[i] + msq[j] - 2.0 * (mid[i, 0] * mid[j, 0] + mid[i, 1] * mid[j, 1])
        lower = np.sqrt(max(d2, 0.0)) - (bnd[i] + bnd[j])
        if lower < reach:
            ax, ay = joints[i, 0], joints[i, 1]
            bx, by = joints[i + 1, 0], joints[i + 1, 1]
            cx, cy = joints[j, 0], joints[j, 1]
            ex, ey = joints[j + 1, 0], joints[j + 1, 1]
            s, t = segment_segment(ax, ay, 0.0, bx, by, 0.0, cx, cy, 0.0, ex, ey, 0.0)
            dx = (ax + s * (bx - ax)) - (cx + t * (ex - cx))
            dy = (ay + s * (by - ay)) - (cy + t * (ey - cy))
            lower = np.sqrt(dx * dx + dy * dy) - chain[1, i] - chain[1, j]
        srho[p] = lower
        if not lower - srho0 > 0.0:
            safe = False
    if sc[HAS_LIMITS] > 0.0:
        pole = sc[JOINT_POLE] > 0.0
        jr0 = sc[JOINT_RHO0]
        for k in range(n):
            mk = min(q[k] - chain[2, k], chain[3, k] - q[k])
            margins[k] = mk
            if pole:
                if not mk > jr0:
                    safe = False
            elif not mk >= 0.0:
                safe = False
    return safe


@njit(cache=True, nogil=True)
def evaluate(
    q: np.ndarray,
    want_value: bool,
    chain: np.ndarray,
    base: np.ndarray,
    obst: np.ndarray,
    pairs: np.ndarray,
    fkind: np.ndarray,
    fpar: np.ndarray,
    flim: np.ndarray,
    sc: np.ndarray,
):
    """Everything :meth:`Problem.evaluate` returns, as fresh arrays.

    Returns:
        joints: (N + 1, 2) joint positions [m].
        orho: (N, M) link/circle distances [m].
        srho: (P,) self-pair distances [m].
        clear_pairs: (N, M) ``orho - rho0`` [m].
        clear_self: (P,) ``srho - self_rho0`` [m].
        clear_joints: (N,) or (0,) joint margins [rad].
        links: (N,) each link's minimum clearance [m] (inf without obstacles).
        minimum: Smallest metric clearance [m].
        value: Total potential [J]; inf when unsafe, 0 when safe and not wanted.
        nrows: Task rows K of the model at this configuration (for its B and D B);
            -1 when q is not finite.
    """
    n = q.shape[0]
    m = obst.shape[0]
    npairs = pairs.shape[0]
    joints = np.empty((n + 1, 2))
    orho = np.empty((n, m))
    srho = np.empty(npairs)
    has_limits = sc[HAS_LIMITS] > 0.0
    margins = np.empty(n if has_limits else 0)
    safe = clearances(q, chain, base, obst, pairs, sc, joints, orho, srho, margins)
    rho0 = sc[RHO0]
    clear_pairs = orho - rho0
    clear_self = srho - sc[SELF_RHO0]
    links = np.full(n, np.inf)
    minimum = np.inf
    for i in range(n):
        for o in range(m):
            links[i] = min(links[i], clear_pairs[i, o])
        minimum = min(minimum, links[i])
    for p in range(npairs):
        minimum = min(minimum, clear_self[p])
    u = 0.0
    if not safe:
        u = np.inf
    elif want_value:
        ex = joints[n, 0] - sc[GOAL_X]
        ey = joints[n, 1] - sc[GOAL_Y]
        u = 0.5 * sc[K_ATT] * (ex * ex + ey * ey)
        for f in range(fkind.shape[0]):
            b = fpar[f]
            kind = fkind[f]
            if kind == OBSTACLE:
                for i in range(n):
                    for o in range(m):
                        if orho[i, o] < b[2]:
                            u += kb.value(b, orho[i, o])
            elif kind == SELF:
                for p in range(npairs):
                    if srho[p] < b[2]:
                        u += kb.value(b, srho[p])
            else:
                for k in range(n):
                    u += kb.value(b, q[k] - flim[f, 0, k])
                for k in range(n):
                    u += kb.value(b, flim[f, 1, k] - q[k])
    npts, npair, nlim = count_terms(q, orho, srho, fkind, fpar, flim, sc)
    nrows = 2 * npts + 2 * npair + nlim
    for k in range(n):
        if not np.isfinite(q[k]):
            nrows = -1  # the caller refuses the configuration
    return joints, orho, srho, clear_pairs, clear_self, margins, links, minimum, u, nrows


@njit(cache=True, nogil=True)
def _add_point_rows(joints, link, px, py, gx, gy, h00, h01, h11, sign, g, rows, drows, r,
                    want_rows):
    """Add ``sign J^T grad`` to g and ``sign J`` / ``sign hess J`` to rows r, r + 1.

    J column k = z x (p - o_k) for k <= link; ``hess`` is symmetric 2x2.
    """
    for k in range(link + 1):
        jx = -(py - joints[k, 1])
        jy = px - joints[k, 0]
        g[k] += sign * (jx * gx + jy * gy)
        if want_rows:
            rows[r, k] += sign * jx
            rows[r + 1, k] += sign * jy
            drows[r, k] += sign * (h00 * jx + h01 * jy)
            drows[r + 1, k] += sign * (h01 * jx + h11 * jy)


@njit(cache=True, nogil=True)
def count_terms(q, orho, srho, fkind, fpar, flim, sc) -> tuple[int, int, int]:
    """(points, self pairs, limit rows) active in the model; the goal is one point."""
    n = q.shape[0]
    points = 1
    npairs = 0
    nlim = 0
    for f in range(fkind.shape[0]):
        b = fpar[f]
        if fkind[f] == OBSTACLE:
            for i in range(n):
                for o in range(orho.shape[1]):
                    if orho[i, o] < b[2]:
                        points += 1
        elif fkind[f] == SELF:
            for p in range(srho.shape[0]):
                if srho[p] < sc[SELF_REACH]:
                    npairs += 1
        else:
            for j in range(n):
                if q[j] - flim[f, 0, j] < b[2]:
                    nlim += 1
                if flim[f, 1, j] - q[j] < b[2]:
                    nlim += 1
    return points, npairs, nlim


@njit(cache=True, nogil=True)
def _distance_hessian(du, d2u, nx, ny, s):
    """Symmetric 2x2 ``u'' n n^T + u' kappa (I - n n^T)`` with kappa = 1/s: (h00, h01, h11)."""
    tang = du / s
    w = d2u - tang
    return w * nx * nx + tang, w * nx * ny, w * ny * ny + tang


@njit(cache=True, nogil=True)
def model_rows(
    q: np.ndarray,
    joints: np.ndarray,
    orho: np.ndarray,
    srho: np.ndarray,
    want_hessian: bool,
    want_rows: bool,
    rows: np.ndarray,
    drows: np.ndarray,
    chain: np.ndarray,
    obst: np.ndarray,
    pairs: np.ndarray,
    fkind: np.ndarray,
    fpar: np.ndarray,
    flim: np.ndarray,
    sc: np.ndarray,
):
    """g, the task rows B and D B (when ``want_rows``), and H at an evaluated configuration.

    ``want_rows`` False leaves ``rows`` and ``drows`` alone (they may be (0, nq)): the
    fused iteration's safeguarded step needs H only.

    H is assembled in O(N^2 + K) by the suffix sums of :mod:`newtonapf.kernels.suffix`
    (equal to ``B^T D B``, which is never formed); B and D B cost O(K N) and are kept for
    the Newton step's span rule. Row order follows the reference: goal rows, then each
    field's active points in the problem's order (obstacle pairs link-major, self pairs
    in pair order, lower limits then upper limits).

    ``rows`` and ``drows`` are zeros of shape (K, nq) from the caller (K from
    :func:`evaluate`; (0, nq) without the Hessian), filled here with B and D B: NumPy's
    zeroed allocation is far cheaper than numba's for the large K of long chains.

    Returns:
        value: Total potential of the active terms [J].
        g: (nq,) gradient [J/rad].
        h: (nq, nq) symmetric H [J/rad^2], or (0, 0) without the Hessian.
        scale: Trace of the goal's joint-space Hessian [J/rad^2] (1 when it is 0).
    """
    n = q.shape[0]
    m = orho.shape[1]
    npts, npair, nlim = count_terms(q, orho, srho, fkind, fpar, flim, sc)
    g = np.zeros(n)
    # Control points and pairs for the suffix-sum Hessian.
    plink = np.empty(npts, dtype=np.int64)
    ppts = np.empty((npts, 2))
    phess = np.empty((npts, 2, 2))
    la = np.empty(npair, dtype=np.int64)
    lb = np.empty(npair, dtype=np.int64)
    pa = np.empty((npair, 2))
    pb = np.empty((npair, 2))
    shess = np.empty((npair, 2, 2))
    ljoint = np.empty(nlim, dtype=np.int64)
    ld2u = np.empty(nlim)
    k_att = sc[K_ATT]
    ex = joints[n, 0] - sc[GOAL_X]
    ey = joints[n, 1] - sc[GOAL_Y]
    value = 0.5 * k_att * (ex * ex + ey * ey)
    _add_point_rows(joints, n - 1, joints[n, 0], joints[n, 1], k_att * ex, k_att * ey,
                    k_att, 0.0, k_att, 1.0, g, rows, drows, 0, want_rows)
    plink[0] = n - 1
    ppts[0, 0] = joints[n, 0]
    ppts[0, 1] = joints[n, 1]
    phess[0, 0, 0] = k_att
    phess[0, 0, 1] = 0.0
    phess[0, 1, 0] = 0.0
    phess[0, 1, 1] = k_att
    scale = 0.0
    for k in range(n):
        jx = -(joints[n, 1] - joints[k, 1])
        jy = joints[n, 0] - joints[k, 0]
        scale += k_att * (jx * jx + jy * jy)
    r = 2
    ip = 1
    iq = 0
    il = 0
    for f in range(fkind.shape[0]):
        b = fpar[f]
        kind = fkind[f]
        if kind == OBSTACLE:
            for i in range(n):
                ax, ay = joints[i, 0], joints[i, 1]
                bx, by = joints[i + 1, 0], joints[i + 1, 1]
                for o in range(m):
                    rho = orho[i, o]
                    if not rho < b[2]:
                        continue
                    cx, cy = obst[o, 0], obst[o, 1]
                    t = project_point(ax, ay, 0.0, bx, by, 0.0, cx, cy, 0.0)
                    px = ax + t * (bx - ax)
                    py = ay + t * (by - ay)
                    dx = px - cx
                    dy = py - cy
                    s = max(np.sqrt(dx * dx + dy * dy), 1e-300)
                    u, du, d2u = kb.derivatives(b, rho)
                    value += u
                    nx, ny = dx / s, dy / s
                    h00, h01, h11 = _distance_hessian(du, d2u, nx, ny, s)
                    _add_point_rows(joints, i, px, py, du * nx, du * ny, h00, h01, h11, 1.0,
                                    g, rows, drows, r, want_rows)
                    r += 2 if want_rows else 0
                    plink[ip] = i
                    ppts[ip, 0] = px
                    ppts[ip, 1] = py
                    phess[ip, 0, 0] = h00
                    phess[ip, 0, 1] = h01
                    phess[ip, 1, 0] = h01
                    phess[ip, 1, 1] = h11
                    ip += 1
        elif kind == SELF:
            for p in range(pairs.shape[0]):
                rho = srho[p]
                if not rho < sc[SELF_REACH]:
                    continue
                i = pairs[p, 0]
                j = pairs[p, 1]
                ax, ay = joints[i, 0], joints[i, 1]
                bx, by = joints[i + 1, 0], joints[i + 1, 1]
                cx, cy = joints[j, 0], joints[j, 1]
                ex_, ey_ = joints[j + 1, 0], joints[j + 1, 1]
                s_, t_ = segment_segment(ax, ay, 0.0, bx, by, 0.0, cx, cy, 0.0, ex_, ey_, 0.0)
                p1x = ax + s_ * (bx - ax)
                p1y = ay + s_ * (by - ay)
                p2x = cx + t_ * (ex_ - cx)
                p2y = cy + t_ * (ey_ - cy)
                dx = p1x - p2x
                dy = p1y - p2y
                s = max(np.sqrt(dx * dx + dy * dy), 1e-300)
                u, du, d2u = kb.derivatives(b, rho)
                value += u
                nx, ny = dx / s, dy / s
                h00, h01, h11 = _distance_hessian(du, d2u, nx, ny, s)
                _add_point_rows(joints, i, p1x, p1y, du * nx, du * ny, h00, h01, h11, 1.0,
                                g, rows, drows, r, want_rows)
                _add_point_rows(joints, j, p2x, p2y, du * nx, du * ny, h00, h01, h11, -1.0,
                                g, rows, drows, r, want_rows)
                r += 2 if want_rows else 0
                la[iq] = i
                lb[iq] = j
                pa[iq, 0] = p1x
                pa[iq, 1] = p1y
                pb[iq, 0] = p2x
                pb[iq, 1] = p2y
                shess[iq, 0, 0] = h00
                shess[iq, 0, 1] = h01
                shess[iq, 1, 0] = h01
                shess[iq, 1, 1] = h11
                iq += 1
        else:
            for side in range(2):
                for j in range(n):
                    mj = q[j] - flim[f, 0, j] if side == 0 else flim[f, 1, j] - q[j]
                    if not mj < b[2]:
                        continue
                    sign = 1.0 if side == 0 else -1.0
                    u, du, d2u = kb.derivatives(b, mj)
                    value += u
                    g[j] += sign * du
                    ljoint[il] = j
                    ld2u[il] = d2u
                    il += 1
                    if want_rows:
                        rows[r, j] = sign
                        drows[r, j] = d2u * sign
                        r += 1
    if want_hessian:
        h = np.zeros((n, n))
        origins = joints[:n]
        planar_points_hessian(origins, plink, ppts, phess, h)
        if npair:
            planar_pairs_hessian(origins, la, pa, lb, pb, shess, h)
        for k in range(nlim):
            h[ljoint[k], ljoint[k]] += ld2u[k]
        for a in range(n):
            for c in range(a + 1, n):
                v = 0.5 * (h[a, c] + h[c, a])
                h[a, c] = v
                h[c, a] = v
    else:
        h = np.zeros((0, 0))
    return value, g, h, scale if scale > 0.0 else 1.0


@njit(cache=True, nogil=True)
def model(q, joints, orho, srho, want_hessian, rows, drows, chain, obst, pairs, fkind, fpar,
          flim, sc):
    """:func:`model_rows` with the task rows exactly when the Hessian is wanted."""
    return model_rows(q, joints, orho, srho, want_hessian, want_hessian, rows, drows, chain,
                      obst, pairs, fkind, fpar, flim, sc)


@njit(cache=True, nogil=True)
def motion_bound(
    dq: np.ndarray, cum: np.ndarray, joints: np.ndarray, out: np.ndarray
) -> None:
    """:meth:`PlanarChain.motion_bound` from a state, the smaller of both bounds, into out."""
    n = dq.shape[0]
    c = np.empty(n)
    e = np.empty(n)
    acc_c = 0.0
    acc_e = 0.0
    for k in range(n):
        a = abs(dq[k])
        acc_c += a
        acc_e += a * cum[k]
        c[k] = acc_c
        e[k] = acc_e
    # prev[k] = |o_i - o_k|, carried from row to row: each distance is taken once.
    prev = np.zeros(n + 1)
    for i in range(n):
        loose = cum[i + 1] * c[i] - e[i]
        tight = 0.0
        for k in range(i + 1):
            a = abs(dq[k])
            d1 = prev[k]
            d2 = np.sqrt((joints[i + 1, 0] - joints[k, 0]) ** 2
                         + (joints[i + 1, 1] - joints[k, 1]) ** 2)
            prev[k] = d2
            c0 = c[k - 1] if k > 0 else 0.0
            e0 = e[k - 1] if k > 0 else 0.0
            bnd = cum[i + 1] * (c[i] - c0) - (e[i] - e0)
            tight += (max(d1, d2) + bnd) * a
        out[i] = min(loose, tight)


@njit(cache=True, nogil=True)
def loose_bound(dq: np.ndarray, cum: np.ndarray, out: np.ndarray) -> None:
    """:meth:`PlanarChain.motion_bound` without a state, into out."""
    acc_c = 0.0
    acc_e = 0.0
    for k in range(dq.shape[0]):
        a = abs(dq[k])
        acc_c += a
        acc_e += a * cum[k]
        out[k] = cum[k + 1] * acc_c - acc_e


@njit(cache=True, nogil=True)
def time_to_contact(links: np.ndarray, self_clear: np.ndarray, pairs: np.ndarray,
                    bound: np.ndarray) -> float:
    """Smallest step fraction after which a pair could reach its forbidden zone.

    Args:
        links: (N,) each link's minimum obstacle clearance [m].
        self_clear: (P,) self-pair clearances [m].
        pairs: (P, 2) self-collision link pairs.
        bound: (N,) speed bound of each link [m per unit step].
    """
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
def joint_fraction(lower: np.ndarray, upper: np.ndarray, q: np.ndarray, dq: np.ndarray) -> float:
    """Largest t in [0, 1] keeping ``q + t dq`` inside the limits (as the reference)."""
    t = 1.0
    for k in range(q.shape[0]):
        if dq[k] > 0.0:
            t = min(t, (upper[k] - q[k]) / dq[k])
        elif dq[k] < 0.0:
            t = min(t, (lower[k] - q[k]) / dq[k])
    return max(t, 0.0)


@njit(cache=True, nogil=True)
def pair_clearances(orho, srho, rho0, srho0, links, self_clear) -> None:
    """Each link's smallest obstacle clearance and each self pair's, from the distances.

    Fills ``links`` (N,) with ``min_o orho[i, o] - rho0`` (inf without obstacles) and
    ``self_clear`` (P,) with ``srho - srho0`` [m], as :class:`Clearance` has them.
    """
    for i in range(orho.shape[0]):
        v = np.inf
        for o in range(orho.shape[1]):
            v = min(v, orho[i, o] - rho0)
        links[i] = v
    for p in range(srho.shape[0]):
        self_clear[p] = srho[p] - srho0


@njit(cache=True, nogil=True)
def step_check(
    q0: np.ndarray,
    dq: np.ndarray,
    max_evals: int,
    joints0: np.ndarray,
    links0: np.ndarray,
    self0: np.ndarray,
    chain: np.ndarray,
    base: np.ndarray,
    cum: np.ndarray,
    obst: np.ndarray,
    pairs: np.ndarray,
    sc: np.ndarray,
) -> tuple[bool, int]:
    """Conservative advancement along ``q0 + t dq`` up to (not including) the end point.

    The algorithm of :func:`newtonapf.solver.safety.step_is_safe`, step for step: the
    configuration-free motion bound, the start state's bound if that cannot prove it,
    then advance by the time to contact, re-measure and tighten the bound from there.

    Returns:
        clear: False when the path is proved unsafe (or the budget ran out); True when
            it is clear up to the end point, which the caller then evaluates.
        evals: Distance queries made.
    """
    n = q0.shape[0]
    if sc[HAS_LIMITS] > 0.0 and joint_fraction(chain[2], chain[3], q0, dq) < 1.0:
        return False, 0
    bound = np.empty(n)
    loose_bound(dq, cum, bound)
    if time_to_contact(links0, self0, pairs, bound) < 1.0:
        motion_bound(dq, cum, joints0, bound)
    links = links0.copy()
    self_clear = self0.copy()
    m = obst.shape[0]
    joints = np.empty((n + 1, 2))
    orho = np.empty((n, m))
    srho = np.empty(pairs.shape[0])
    margins = np.empty(n if sc[HAS_LIMITS] > 0.0 else 0)
    rest = np.empty(n)
    q = np.empty(n)
    step = np.empty(n)
    t = 0.0
    evals = 0
    rho0 = sc[RHO0]
    srho0 = sc[SELF_RHO0]
    while True:
        tau = time_to_contact(links, self_clear, pairs, bound)
        if t + tau >= 1.0:
            break
        if tau <= 1e-9 or evals >= max_evals:
            return False, evals
        t += tau
        for k in range(n):
            q[k] = q0[k] + t * dq[k]
        safe = clearances(q, chain, base, obst, pairs, sc, joints, orho, srho, margins)
        evals += 1
        if not safe:
            return False, evals
        pair_clearances(orho, srho, rho0, srho0, links, self_clear)
        for k in range(n):
            step[k] = (1.0 - t) * dq[k]
        motion_bound(step, cum, joints, rest)
        for i in range(n):
            bound[i] = min(bound[i], rest[i] / (1.0 - t))
    return True, evals
