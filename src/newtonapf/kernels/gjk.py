"""Distance from a segment to a convex polytope core by GJK, and its penetration depth.

:func:`segment_core` runs GJK (Gilbert, Johnson and Keerthi 1988) on the Minkowski
difference ``D = core - segment``, with the support functions of
:mod:`newtonapf.kernels.support` and the signed-volume sub-algorithm of Montanari,
Petrinic and Barbieri (ACM TOG 2017): the closest point of each simplex to the origin
from signed areas and volumes, falling back to the faces whose signs disagree. Both
shapes are polytopes, so GJK ends after finitely many steps on the exact closest
features; it stops when the support point no longer advances (``|v|^2 - v . w <=
1e-13 |v|^2``), when it repeats a simplex vertex, or when a step makes no progress.
The distance is then exact to rounding (a relative 1e-13 at worst).

When the cores overlap, :func:`penetration` gives the exact depth without EPA: the
origin is inside D, so the depth is the smallest support value ``h_D(n)`` over D's
facet normals, and D's facet normals are among the core's facet normals and the cross
products of its edge directions with the segment (and with the sweep, and sweep x
segment). Every other unit direction gives a larger ``h_D``, so the minimum over that
superset is the depth, and its direction is the one along which the segment leaves.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels.layout import SWEEP, P
from newtonapf.kernels.support import (
    core_support,
    count_directions,
    face_direction,
    is_swept,
)

_MAX_ITERATIONS = 64
_REL = 1e-13
"""GJK's relative stopping gap: ``|v|^2 - v . w <= _REL |v|^2``."""


@njit(cache=True, nogil=True, inline="always")
def _edge(W, i, j):
    """(lambda_i, lambda_j, |v|^2) of the point of segment ``W[i] W[j]`` nearest 0."""
    tx, ty, tz = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    tt = tx * tx + ty * ty + tz * tz
    pt = W[i, 0] * tx + W[i, 1] * ty + W[i, 2] * tz
    if pt >= 0.0 or not tt > 0.0:
        u = 0.0
    elif -pt >= tt:
        u = 1.0
    else:
        u = -pt / tt
    vx = (1.0 - u) * W[i, 0] + u * W[j, 0]
    vy = (1.0 - u) * W[i, 1] + u * W[j, 1]
    vz = (1.0 - u) * W[i, 2] + u * W[j, 2]
    return 1.0 - u, u, vx * vx + vy * vy + vz * vz


@njit(cache=True, nogil=True, inline="always")
def _cross_dot(nx, ny, nz, p, q):
    """``n . (p x q)`` for 3-vectors p and q given as rows."""
    return (nx * (p[1] * q[2] - p[2] * q[1]) + ny * (p[2] * q[0] - p[0] * q[2])
            + nz * (p[0] * q[1] - p[1] * q[0]))


@njit(cache=True, nogil=True)
def _triangle(W, i, j, k):
    """(lambda_i, lambda_j, lambda_k, |v|^2) of the point of triangle ijk nearest 0."""
    e1x, e1y, e1z = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    e2x, e2y, e2z = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    nn = nx * nx + ny * ny + nz * nz
    e11 = e1x * e1x + e1y * e1y + e1z * e1z
    e22 = e2x * e2x + e2y * e2y + e2z * e2z
    ci = cj = ck = -1.0
    if nn > 1e-24 * e11 * e22:
        # Barycentric coordinates of the origin's projection, times |n|^2.
        ci = _cross_dot(nx, ny, nz, W[j], W[k])
        cj = _cross_dot(nx, ny, nz, W[k], W[i])
        ck = _cross_dot(nx, ny, nz, W[i], W[j])
        if ci > 0.0 and cj > 0.0 and ck > 0.0:
            s = ci + cj + ck
            li, lj, lk = ci / s, cj / s, ck / s
            vx = li * W[i, 0] + lj * W[j, 0] + lk * W[k, 0]
            vy = li * W[i, 1] + lj * W[j, 1] + lk * W[k, 1]
            vz = li * W[i, 2] + lj * W[j, 2] + lk * W[k, 2]
            return li, lj, lk, vx * vx + vy * vy + vz * vz
    best = np.inf
    li = lj = lk = 0.0
    if not ci > 0.0:  # the edge opposite i
        a, b, vv = _edge(W, j, k)
        if vv < best:
            best, li, lj, lk = vv, 0.0, a, b
    if not cj > 0.0:
        a, b, vv = _edge(W, i, k)
        if vv < best:
            best, li, lj, lk = vv, a, 0.0, b
    if not ck > 0.0:
        a, b, vv = _edge(W, i, j)
        if vv < best:
            best, li, lj, lk = vv, a, b, 0.0
    return li, lj, lk, best


@njit(cache=True, nogil=True, inline="always")
def _volume(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """Signed volume (times 6) of the tetrahedron abcd: ``(b - a) . ((c - a) x (d - a))``."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    wx, wy, wz = dx - ax, dy - ay, dz - az
    return ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx)


@njit(cache=True, nogil=True)
def _tetrahedron(W, lam):
    """Nearest point of the tetrahedron W[0..3] to 0 into lam (4,); (|v|^2, inside)."""
    w = W
    vol = _volume(w[0, 0], w[0, 1], w[0, 2], w[1, 0], w[1, 1], w[1, 2], w[2, 0], w[2, 1],
                  w[2, 2], w[3, 0], w[3, 1], w[3, 2])
    c = np.empty(4)
    c[0] = _volume(0.0, 0.0, 0.0, w[1, 0], w[1, 1], w[1, 2], w[2, 0], w[2, 1], w[2, 2],
                   w[3, 0], w[3, 1], w[3, 2])
    c[1] = _volume(w[0, 0], w[0, 1], w[0, 2], 0.0, 0.0, 0.0, w[2, 0], w[2, 1], w[2, 2],
                   w[3, 0], w[3, 1], w[3, 2])
    c[2] = _volume(w[0, 0], w[0, 1], w[0, 2], w[1, 0], w[1, 1], w[1, 2], 0.0, 0.0, 0.0,
                   w[3, 0], w[3, 1], w[3, 2])
    c[3] = _volume(w[0, 0], w[0, 1], w[0, 2], w[1, 0], w[1, 1], w[1, 2], w[2, 0], w[2, 1],
                   w[2, 2], 0.0, 0.0, 0.0)
    agree = 0
    for i in range(4):
        if (c[i] > 0.0 and vol > 0.0) or (c[i] < 0.0 and vol < 0.0):
            agree += 1
    if agree == 4:
        for i in range(4):
            lam[i] = c[i] / vol
        return 0.0, True
    best = np.inf
    for drop in range(4):
        if (c[drop] > 0.0 and vol > 0.0) or (c[drop] < 0.0 and vol < 0.0):
            continue
        i, j, k = (drop + 1) % 4, (drop + 2) % 4, (drop + 3) % 4
        li, lj, lk, vv = _triangle(W, i, j, k)
        if vv < best:
            best = vv
            lam[drop] = 0.0
            lam[i] = li
            lam[j] = lj
            lam[k] = lk
    return best, False


@njit(cache=True, nogil=True)
def segment_core(obst, hull, o, ax, ay, az, bx, by, bz):
    """Closest points of the segment ``[a, b]`` and obstacle o's (swept) core, by GJK.

    Returns:
        dist: ``|p - w|`` [m]; 0 when the cores overlap or touch.
        tau: The point p = a + tau (b - a) of the segment.
        wx, wy, wz: The witness w on the core's surface [m] (world).
        support: Distinct core vertices the witness is a combination of (1 a vertex,
            2 an edge, 3 or more a face).
        overlap: Whether the cores overlap or touch (then see :func:`penetration`).
    """
    W = np.empty((4, 3))
    A = np.empty((4, 3))
    T = np.empty(4)
    lam = np.empty(4)
    tmp = np.empty(4)
    dx, dy, dz = bx - ax, by - ay, bz - az
    rx = 0.5 * (ax + bx) - obst[o, P]
    ry = 0.5 * (ay + by) - obst[o, P + 1]
    rz = 0.5 * (az + bz) - obst[o, P + 2]
    if rx == 0.0 and ry == 0.0 and rz == 0.0:
        rx = 1.0
    sx, sy, sz = core_support(obst, hull, o, rx, ry, rz)
    t = 0.0 if -(rx * dx + ry * dy + rz * dz) <= 0.0 else 1.0  # link support along -r
    W[0, 0] = sx - (ax + t * dx)
    W[0, 1] = sy - (ay + t * dy)
    W[0, 2] = sz - (az + t * dz)
    A[0, 0], A[0, 1], A[0, 2] = sx, sy, sz
    T[0] = t
    lam[0] = 1.0
    n = 1
    vx, vy, vz = W[0, 0], W[0, 1], W[0, 2]
    overlap = False
    lower = 0.0
    converged = False
    for _ in range(_MAX_ITERATIONS):
        vv = vx * vx + vy * vy + vz * vz
        if vv == 0.0:
            overlap = True
            converged = True
            break
        sx, sy, sz = core_support(obst, hull, o, -vx, -vy, -vz)
        t = 1.0 if vx * dx + vy * dy + vz * dz > 0.0 else 0.0  # link support along v
        px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
        if t == 1.0:
            px, py, pz = bx, by, bz
        wx, wy, wz = sx - px, sy - py, sz - pz
        vw = vx * wx + vy * wy + vz * wz
        if vw > 0.0:
            lower = max(lower, vw / np.sqrt(vv))
        if vv - vw <= _REL * vv:
            converged = True
            break
        dup = False
        for i in range(n):
            if W[i, 0] == wx and W[i, 1] == wy and W[i, 2] == wz:
                dup = True
        if dup:
            converged = True
            break
        W[n, 0], W[n, 1], W[n, 2] = wx, wy, wz
        A[n, 0], A[n, 1], A[n, 2] = sx, sy, sz
        T[n] = t
        m = n + 1
        inside = False
        if m == 2:
            tmp[0], tmp[1], nv = _edge(W, 0, 1)
        elif m == 3:
            tmp[0], tmp[1], tmp[2], nv = _triangle(W, 0, 1, 2)
        else:
            nv, inside = _tetrahedron(W, tmp)
        if inside:
            overlap = True
            converged = True
            break
        if not nv < vv:
            converged = True  # no progress: the previous simplex is the answer
            break
        k = 0
        for i in range(m):
            if tmp[i] > 0.0:
                W[k, 0], W[k, 1], W[k, 2] = W[i, 0], W[i, 1], W[i, 2]
                A[k, 0], A[k, 1], A[k, 2] = A[i, 0], A[i, 1], A[i, 2]
                T[k] = T[i]
                lam[k] = tmp[i]
                k += 1
        n = k
        vx = vy = vz = 0.0
        for i in range(n):
            vx += lam[i] * W[i, 0]
            vy += lam[i] * W[i, 1]
            vz += lam[i] * W[i, 2]
    tau = 0.0
    wx = wy = wz = 0.0
    for i in range(n):
        tau += lam[i] * T[i]
        wx += lam[i] * A[i, 0]
        wy += lam[i] * A[i, 1]
        wz += lam[i] * A[i, 2]
    tau = min(max(tau, 0.0), 1.0)
    support = 0
    for i in range(n):
        fresh = True
        for j in range(i):
            if A[j, 0] == A[i, 0] and A[j, 1] == A[i, 1] and A[j, 2] == A[i, 2]:
                fresh = False
        if fresh:
            support += 1
    if overlap:
        return 0.0, tau, wx, wy, wz, support, True
    ex = ax + tau * dx - wx
    ey = ay + tau * dy - wy
    ez = az + tau * dz - wz
    dist = np.sqrt(ex * ex + ey * ey + ez * ez)
    if not converged:
        dist = min(dist, lower)  # never over-estimate, even without convergence
    return dist, tau, wx, wy, wz, support, False


@njit(cache=True, nogil=True, inline="always")
def _depth(obst, hull, o, ax, ay, az, bx, by, bz, nx, ny, nz):
    """``h_D(n) = max over the core of n . x - min over [a, b] of n . y`` for unit n."""
    sx, sy, sz = core_support(obst, hull, o, nx, ny, nz)
    return (nx * sx + ny * sy + nz * sz) - min(nx * ax + ny * ay + nz * az,
                                               nx * bx + ny * by + nz * bz)


@njit(cache=True, nogil=True)
def _try(obst, hull, o, ax, ay, az, bx, by, bz, ux, uy, uz, best, bx_, by_, bz_):
    """The smaller of ``best`` and h_D along +-unit(u); (best, its direction)."""
    nn = ux * ux + uy * uy + uz * uz
    if not nn > 1e-300:
        return best, bx_, by_, bz_
    s = 1.0 / np.sqrt(nn)
    ux, uy, uz = ux * s, uy * s, uz * s
    for sign in (1.0, -1.0):
        h = _depth(obst, hull, o, ax, ay, az, bx, by, bz, sign * ux, sign * uy, sign * uz)
        if h < best:
            best, bx_, by_, bz_ = h, sign * ux, sign * uy, sign * uz
    return best, bx_, by_, bz_


@njit(cache=True, nogil=True)
def penetration(obst, hull, o, ax, ay, az, bx, by, bz):
    """(depth [m], nx, ny, nz) of the segment ``[a, b]`` into obstacle o's (swept) core.

    Translating the segment by ``depth n`` makes it touch the core; n is the unit
    normal from the obstacle towards the segment. A negative depth means the two are
    in fact apart (by less than GJK could tell).
    """
    dx, dy, dz = bx - ax, by - ay, bz - az
    ex, ey, ez = obst[o, SWEEP], obst[o, SWEEP + 1], obst[o, SWEEP + 2]
    swept = is_swept(obst, o)
    best, nx, ny, nz = np.inf, 0.0, 0.0, 1.0
    nf, ne = count_directions(obst, o)
    for k in range(nf):
        fx, fy, fz = face_direction(obst, hull, o, k, False)
        best, nx, ny, nz = _try(obst, hull, o, ax, ay, az, bx, by, bz, fx, fy, fz, best,
                                nx, ny, nz)
    # Any unit direction bounds the depth from above, so a near-parallel cross product
    # (a direction of no facet, badly rounded) can do no harm.
    for k in range(ne):
        ux, uy, uz = face_direction(obst, hull, o, k, True)
        cx, cy, cz = uy * dz - uz * dy, uz * dx - ux * dz, ux * dy - uy * dx
        best, nx, ny, nz = _try(obst, hull, o, ax, ay, az, bx, by, bz, cx, cy, cz, best,
                                nx, ny, nz)
        if swept:
            cx, cy, cz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
            best, nx, ny, nz = _try(obst, hull, o, ax, ay, az, bx, by, bz, cx, cy, cz, best,
                                    nx, ny, nz)
    if swept:
        cx, cy, cz = ey * dz - ez * dy, ez * dx - ex * dz, ex * dy - ey * dx
        best, nx, ny, nz = _try(obst, hull, o, ax, ay, az, bx, by, bz, cx, cy, cz, best,
                                nx, ny, nz)
    if best == np.inf:
        best = 0.0
    return best, nx, ny, nz
