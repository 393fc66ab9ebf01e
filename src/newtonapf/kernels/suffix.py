r"""Eq. 3's Hessian of control points in O(nq^2 + m): suffix sums over the chain.

The paper's Hessian ``H = sum_p J_p^T h_p J_p`` is the joint-space "mass matrix" of point
masses whose mass is each control point's Cartesian Hessian ``h_p`` (3 x 3, or 2 x 2 in
the plane). Built as ``B^T (D B)`` it costs O(m nq^2) for m points. The kernels here build
it the way the composite-rigid-body algorithm builds a mass matrix: moments of the points
are summed once from the tip towards the base, and every entry is then O(1). Every kernel
ADDS its result to ``out`` (nq, nq), so that several fields can share one matrix.

Notation and preconditions (serial chains)
------------------------------------------
Joint k has world axis ``a_k`` (unit, (3,)) through the world point ``o_k``; in the plane
every axis is z, and ``z x r = E r`` with ``E = [[0, -1], [1, 0]]``. Joints are numbered
from the base, and a point that ``moves`` with ``M`` joints is moved by joints
``0 .. M - 1``. So the column k of a point's position Jacobian is

    J_p[:, k] = a_k x (p - o_k)  for k < M_p,  and 0 beyond.

Planar chains give the point's link ``l`` instead, moved by joints ``0 .. l``, i.e.
``M = l + 1``; a negative link (the fixed base) gives ``M = 0``, no contribution. Only
the symmetric part of each ``h_p`` is used (``J^T h J`` sees nothing else). A link
or count beyond the chain is clamped to it (moved by every joint), never read out of
bounds. ``[r]x`` is the cross-product matrix, ``[r]x v = r x v``.

Points (the composite-rigid-body form)
--------------------------------------
With ``P_p = [I, -[p]x]`` and the twist of joint k, ``S_k = (o_k x a_k, a_k)`` (linear
part at the world origin first), ``J_p[:, k] = P_p S_k``, so for ``i, j < M_p``

    (J_p^T h_p J_p)_ij = S_i^T (P_p^T h_p P_p) S_j,   H_ij = S_i^T K_max(i,j) S_j,

with ``K_k = sum_(p: M_p > k) P_p^T h_p P_p`` a suffix sum of 6 x 6 tensors over the
chain. Rounding: at the world origin the moments grow like ``|p|^2``, while the entries
near the tip are only ``|p - o_k|^2``. So the moments are kept about the joint origin
``o_j`` instead, and moved from ``o_(j+1)`` to ``o_j`` as the sum runs down the chain (the
parallel-axis theorem). With ``q = p - o_j`` and the three 3 x 3 moments

    A_j = sum h_p,   B_j = sum h_p [q]x,   C_j = sum [q]x h_p [q]x     (over M_p > j),

and ``i <= j`` (``max(i, j) = j``; H is symmetric), writing
``a_i x (p - o_i) = a_i x (o_j - o_i) + a_i x q``:

    H_ij = -(a_i x (o_j - o_i)) . (B_j a_j) - a_i . (C_j a_j).

Moving the reference from ``o_(j+1)`` to ``o_j`` is ``q -> q + d`` with
``d = o_(j+1) - o_j``:

    B <- B + A [d]x,   C <- C - T - T^T + [d]x A [d]x,   T = B^T [d]x  (the old B),

since ``sum [q]x h = -B^T`` for symmetric h, and ``[d]x B = -T^T``. Points
are first summed into the bucket of the last joint that moves them (their moments about
that joint's origin), so the cost is O(m) for the buckets, O(nq) for the suffix sums and
O(nq^2) for the entries. In the plane the same holds with scalars: with ``h~ = E^T h E``,
``f_j = sum h~ q`` and ``c_j = sum q^T h~ q``, ``H_ij = c_j + (o_j - o_i) . f_j``, and the
shift is ``c <- c + 2 d . f + d^T A d``, ``f <- f + A d``.

Angular rows (orientation)
--------------------------
An angular-velocity Jacobian has columns ``a_k`` for ``k < M``:
``H_ij = a_i^T (sum_(M_p > max(i,j)) h_p) a_j``, a suffix sum of 3 x 3 tensors.

Self-collision pairs (the two-index grid)
-----------------------------------------
A pair's task coordinate is ``p_a - p_b``, with Jacobian ``J_a - J_b``. On a serial
chain the two points share joints ``k < s = min(M_a, M_b)``, and there the lever arms
cancel: ``J[:, k] = a_k x (p_a - p_b) = a_k x d``. The joints ``s <= k < t = max(M_a,
M_b)`` move only the farther point ``p_t``, with sign ``sigma`` (+1 if it is ``p_a``):
``J[:, k] = sigma a_k x (p_t - o_k)``. The cross terms of ``(J_a - J_b)^T h (J_a - J_b)``
are thus three blocks of a grid indexed by the pair's two numbers (s, t); for
``i <= j`` and ``q = p_t - o_j``:

1. ``j < s`` (both columns shared): ``a_i^T N a_j`` with ``N = [d]x^T h [d]x``; summed
   over pairs with ``s > j``: a suffix sum over s.
2. ``i < s <= j < t`` (column i shared, j not): ``sigma (a_i x d)^T h (a_j x q) =
   -a_i . (Z a_j)`` with ``Z = sigma [d]x h [q]x``; summed over pairs with ``t > j`` and
   ``i < s <= j``.
3. ``s <= i <= j < t`` (neither shared): the point formula above for ``p_t``, summed
   over pairs with ``t > j`` and ``s <= i``.

The sum runs down j: a pair enters when ``j = t - 1``, with its moments kept per s
(arrays over s of A, B, C, Z and ``Y = sigma [d]x h``), all moved to ``o_j`` together
(``Z <- Z + Y [d]x``, and A, B, C as for points). For every j, a prefix sum over
``s <= i`` gives block 3, the same running sum over ``i < s <= j`` block 2, and a suffix
sum over ``s > j`` block 1. That is O(P) to sort the pairs by t, O(nq) per j to move
and sum the moments, O(nq^2) in all. In the plane the blocks are scalars:
``d^T h~ d``, ``sigma d^T h~ q`` and the point formula.

Every kernel is compiled with numba (``nogil``, cached on disk) and allocates only its
O(nq) work arrays.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# --------------------------------------------------------------------------------------
# Small 3-vector / 3 x 3 helpers (no allocation: they write into given arrays).
# --------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _cross(u0, u1, u2, v0, v1, v2):
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


@njit(cache=True, nogil=True)
def _rows_cross(m, d, out):
    """``out = m [d]x``: row r of it is ``m[r] x d``."""
    for r in range(3):
        x, y, z = _cross(m[r, 0], m[r, 1], m[r, 2], d[0], d[1], d[2])
        out[r, 0] = x
        out[r, 1] = y
        out[r, 2] = z


@njit(cache=True, nogil=True)
def _cross_cols(d, m, out):
    """``out = [d]x m``: column c of it is ``d x m[:, c]``."""
    for c in range(3):
        x, y, z = _cross(d[0], d[1], d[2], m[0, c], m[1, c], m[2, c])
        out[0, c] = x
        out[1, c] = y
        out[2, c] = z


@njit(cache=True, nogil=True)
def _sym(h, out):
    """``out = (h + h^T) / 2`` of a (3, 3) array."""
    for r in range(3):
        for c in range(3):
            out[r, c] = 0.5 * (h[r, c] + h[c, r])


@njit(cache=True, nogil=True)
def _matvec(m, v, out, scale):
    """``out = scale * m v`` (3 x 3 times 3)."""
    for r in range(3):
        out[r] = scale * (m[r, 0] * v[0] + m[r, 1] * v[1] + m[r, 2] * v[2])


@njit(cache=True, nogil=True)
def _shift_moments(a, b, c, d, t, ad, dad):
    """Move point moments A, B, C from reference o to o - d (``q -> q + d``), in place.

    ``B <- B + A [d]x``; ``C <- C - T - T^T + [d]x A [d]x`` with ``T = B^T [d]x`` (old B).
    ``t``, ``ad``, ``dad`` are (3, 3) scratch arrays.
    """
    for r in range(3):  # T = B^T [d]x: row r is B[:, r] x d
        x, y, z = _cross(b[0, r], b[1, r], b[2, r], d[0], d[1], d[2])
        t[r, 0] = x
        t[r, 1] = y
        t[r, 2] = z
    _rows_cross(a, d, ad)  # A [d]x
    _cross_cols(d, ad, dad)  # [d]x A [d]x
    for r in range(3):
        for col in range(3):
            c[r, col] += dad[r, col] - t[r, col] - t[col, r]
            b[r, col] += ad[r, col]


@njit(cache=True, nogil=True)
def _add_point_moments(h, q, a, b, c, hq):
    """Add one point's moments about the current reference.

    ``A += h``, ``B += h [q]x``, ``C += [q]x h [q]x``; ``hq`` is (3, 3) scratch.
    """
    _rows_cross(h, q, hq)
    for r in range(3):
        for col in range(3):
            a[r, col] += h[r, col]
            b[r, col] += hq[r, col]
    for col in range(3):  # [q]x (h [q]x): column col is q x hq[:, col]
        x, y, z = _cross(q[0], q[1], q[2], hq[0, col], hq[1, col], hq[2, col])
        c[0, col] += x
        c[1, col] += y
        c[2, col] += z


# --------------------------------------------------------------------------------------
# Planar chains.
# --------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _tilde(h):
    """Packed ``E^T h E`` (xx, xy, yy) of the symmetric part of a (2, 2) h."""
    off = 0.5 * (h[0, 1] + h[1, 0])
    return h[1, 1], -off, h[0, 0]


@njit(cache=True, nogil=True)
def planar_points_hessian(origins, link, points, hess, out):
    """Add ``sum_p J_p^T h_p J_p`` of points on a planar chain to ``out``.

    Args:
        origins: (nq, 2) world position of each joint [m].
        link: (m,) int64 link of each point; link i is moved by joints 0..i, a negative
            link by none.
        points: (m, 2) world positions [m].
        hess: (m, 2, 2) Cartesian Hessians of the points (symmetric part used) [J/m^2].
        out: (nq, nq) matrix the Hessian [J/rad^2] is added to.
    """
    nq = origins.shape[0]
    # Bucket of each joint: moments about its origin of the points whose last joint it is.
    bt = np.zeros((nq, 3))
    bf = np.zeros((nq, 2))
    bc = np.zeros(nq)
    for p in range(link.shape[0]):
        k = min(link[p], nq - 1)  # a link past the tip is the tip: no write out of bounds
        if k < 0:
            continue
        txx, txy, tyy = _tilde(hess[p])
        rx = points[p, 0] - origins[k, 0]
        ry = points[p, 1] - origins[k, 1]
        fx = txx * rx + txy * ry
        fy = txy * rx + tyy * ry
        bt[k, 0] += txx
        bt[k, 1] += txy
        bt[k, 2] += tyy
        bf[k, 0] += fx
        bf[k, 1] += fy
        bc[k] += rx * fx + ry * fy
    axx = axy = ayy = fx = fy = c = 0.0
    for j in range(nq - 1, -1, -1):
        if j < nq - 1:  # parallel-axis move of the moments from o_(j+1) to o_j
            dx = origins[j + 1, 0] - origins[j, 0]
            dy = origins[j + 1, 1] - origins[j, 1]
            mx = axx * dx + axy * dy
            my = axy * dx + ayy * dy
            c += 2.0 * (dx * fx + dy * fy) + dx * mx + dy * my
            fx += mx
            fy += my
        axx += bt[j, 0]
        axy += bt[j, 1]
        ayy += bt[j, 2]
        fx += bf[j, 0]
        fy += bf[j, 1]
        c += bc[j]
        out[j, j] += c
        ox = origins[j, 0]
        oy = origins[j, 1]
        for i in range(j):
            v = c + (ox - origins[i, 0]) * fx + (oy - origins[i, 1]) * fy
            out[i, j] += v
            out[j, i] += v


@njit(cache=True, nogil=True)
def _order_by(key, n):
    """Indices of ``key`` (values in 0..n-1, or < 0 to leave out) grouped by value.

    Returns ``(order, start)``, the items of value v at ``order[start[v]:start[v + 1]]``.
    """
    count = np.zeros(n + 1, dtype=np.int64)
    for x in range(key.shape[0]):
        if key[x] >= 0:
            count[key[x] + 1] += 1
    for v in range(n):
        count[v + 1] += count[v]
    start = count.copy()
    fill = count[:-1].copy()
    order = np.empty(count[n], dtype=np.int64)
    for x in range(key.shape[0]):
        v = key[x]
        if v >= 0:
            order[fill[v]] = x
            fill[v] += 1
    return order, start


@njit(cache=True, nogil=True)
def planar_pairs_hessian(origins, link_a, p_a, link_b, p_b, hess, out):
    """Add ``sum (J_a - J_b)^T h (J_a - J_b)`` of self-collision pairs on a planar chain.

    Args:
        origins: (nq, 2) world position of each joint [m].
        link_a: (P,) int64 link of the first point of each pair (negative: the base).
        p_a: (P, 2) world position of the first point [m].
        link_b: (P,) int64 link of the second point.
        p_b: (P, 2) world position of the second point [m].
        hess: (P, 2, 2) Hessian in the relative position ``p_a - p_b`` [J/m^2].
        out: (nq, nq) matrix the Hessian [J/rad^2] is added to.
    """
    nq = origins.shape[0]
    npair = link_a.shape[0]
    tkey = np.empty(npair, dtype=np.int64)
    e1 = np.zeros(nq + 1)  # block 1 scalars d^T h~ d, by s
    for x in range(npair):
        ma = min(max(link_a[x] + 1, 0), nq)
        mb = min(max(link_b[x] + 1, 0), nq)
        s = min(ma, mb)
        t = max(ma, mb)
        tkey[x] = t - 1 if t > s else -1
        if s > 0:
            txx, txy, tyy = _tilde(hess[x])
            dx = p_a[x, 0] - p_b[x, 0]
            dy = p_a[x, 1] - p_b[x, 1]
            e1[s] += dx * (txx * dx + txy * dy) + dy * (txy * dx + tyy * dy)
    order, start = _order_by(tkey, nq)
    # Per s: A = sum h~ (packed), f = sum h~ q, c = sum q^T h~ q (block 3);
    # v = sum sigma h~ d, w = sum sigma d^T h~ q (block 2). All about o_j.
    at = np.zeros((nq, 3))
    f = np.zeros((nq, 2))
    c = np.zeros(nq)
    v = np.zeros((nq, 2))
    w = np.zeros(nq)
    tail = 0.0  # block 1: sum of e1[s] over s > j
    for j in range(nq - 1, -1, -1):
        tail += e1[j + 1]
        if j < nq - 1:
            dx = origins[j + 1, 0] - origins[j, 0]
            dy = origins[j + 1, 1] - origins[j, 1]
            for s in range(j + 1):  # pairs with s > j are never used again
                mx = at[s, 0] * dx + at[s, 1] * dy
                my = at[s, 1] * dx + at[s, 2] * dy
                c[s] += 2.0 * (dx * f[s, 0] + dy * f[s, 1]) + dx * mx + dy * my
                f[s, 0] += mx
                f[s, 1] += my
                w[s] += v[s, 0] * dx + v[s, 1] * dy
        for idx in range(start[j], start[j + 1]):
            x = order[idx]
            ma = min(max(link_a[x] + 1, 0), nq)
            mb = min(max(link_b[x] + 1, 0), nq)
            s = min(ma, mb)
            if ma > mb:
                sigma = 1.0
                px = p_a[x, 0]
                py = p_a[x, 1]
            else:
                sigma = -1.0
                px = p_b[x, 0]
                py = p_b[x, 1]
            txx, txy, tyy = _tilde(hess[x])
            qx = px - origins[j, 0]
            qy = py - origins[j, 1]
            fx = txx * qx + txy * qy
            fy = txy * qx + tyy * qy
            at[s, 0] += txx
            at[s, 1] += txy
            at[s, 2] += tyy
            f[s, 0] += fx
            f[s, 1] += fy
            c[s] += qx * fx + qy * fy
            dx = p_a[x, 0] - p_b[x, 0]
            dy = p_a[x, 1] - p_b[x, 1]
            vx = sigma * (txx * dx + txy * dy)
            vy = sigma * (txy * dx + tyy * dy)
            v[s, 0] += vx
            v[s, 1] += vy
            w[s] += vx * qx + vy * qy
        wtot = 0.0
        for s in range(j + 1):
            wtot += w[s]
        pc = pfx = pfy = pw = 0.0
        ox = origins[j, 0]
        oy = origins[j, 1]
        for i in range(j + 1):
            pc += c[i]
            pfx += f[i, 0]
            pfy += f[i, 1]
            pw += w[i]
            val = tail + (wtot - pw) + pc + (ox - origins[i, 0]) * pfx + (oy - origins[i, 1]) * pfy
            out[i, j] += val
            if i < j:
                out[j, i] += val


# --------------------------------------------------------------------------------------
# Spatial serial chains.
# --------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def spatial_points_hessian(axes, origins, moved, points, hess, out):
    """Add ``sum_p J_p^T h_p J_p`` of points on a spatial serial chain to ``out``.

    Args:
        axes: (nq, 3) world unit axis ``a_k`` of each joint.
        origins: (nq, 3) world point ``o_k`` on each joint's axis [m].
        moved: (m,) int64 number of joints moving each point (joints 0..moved-1).
        points: (m, 3) world positions [m].
        hess: (m, 3, 3) Cartesian Hessians (symmetric part used) [J/m^2].
        out: (nq, nq) matrix the Hessian [J/rad^2] is added to.
    """
    nq = axes.shape[0]
    ba = np.zeros((nq, 3, 3))
    bb = np.zeros((nq, 3, 3))
    bc = np.zeros((nq, 3, 3))
    hs = np.empty((3, 3))
    s1 = np.empty((3, 3))
    s2 = np.empty((3, 3))
    s3 = np.empty((3, 3))
    q = np.empty(3)
    for p in range(moved.shape[0]):
        k = min(moved[p], nq) - 1
        if k < 0:
            continue
        _sym(hess[p], hs)
        for r in range(3):
            q[r] = points[p, r] - origins[k, r]
        _add_point_moments(hs, q, ba[k], bb[k], bc[k], s1)
    a = np.zeros((3, 3))
    b = np.zeros((3, 3))
    c = np.zeros((3, 3))
    d = np.empty(3)
    bv = np.empty(3)
    cv = np.empty(3)
    for j in range(nq - 1, -1, -1):
        if j < nq - 1:
            for r in range(3):
                d[r] = origins[j + 1, r] - origins[j, r]
            _shift_moments(a, b, c, d, s1, s2, s3)
        for r in range(3):
            for col in range(3):
                a[r, col] += ba[j, r, col]
                b[r, col] += bb[j, r, col]
                c[r, col] += bc[j, r, col]
        _matvec(b, axes[j], bv, -1.0)
        _matvec(c, axes[j], cv, -1.0)
        for i in range(j + 1):
            # a_i x (o_j - o_i)
            lx, ly, lz = _cross(
                axes[i, 0], axes[i, 1], axes[i, 2],
                origins[j, 0] - origins[i, 0], origins[j, 1] - origins[i, 1],
                origins[j, 2] - origins[i, 2],
            )
            val = (
                lx * bv[0] + ly * bv[1] + lz * bv[2]
                + axes[i, 0] * cv[0] + axes[i, 1] * cv[1] + axes[i, 2] * cv[2]
            )
            out[i, j] += val
            if i < j:
                out[j, i] += val


@njit(cache=True, nogil=True)
def spatial_angular_hessian(axes, moved, hess, out):
    """Add ``sum_p J_p^T h_p J_p`` for angular rows, ``J_p[:, k] = a_k`` for k < moved.

    Args:
        axes: (nq, 3) world unit axis of each joint.
        moved: (m,) int64 number of joints moving each frame.
        hess: (m, 3, 3) Hessians in the rotation coordinates [J/rad^2].
        out: (nq, nq) matrix the Hessian [J/rad^2] is added to.
    """
    nq = axes.shape[0]
    bucket = np.zeros((nq, 3, 3))
    for p in range(moved.shape[0]):
        k = min(moved[p], nq) - 1
        if k < 0:
            continue
        for r in range(3):
            for col in range(3):
                bucket[k, r, col] += 0.5 * (hess[p, r, col] + hess[p, col, r])
    acc = np.zeros((3, 3))
    u = np.empty(3)
    for j in range(nq - 1, -1, -1):
        for r in range(3):
            for col in range(3):
                acc[r, col] += bucket[j, r, col]
        _matvec(acc, axes[j], u, 1.0)
        for i in range(j + 1):
            val = axes[i, 0] * u[0] + axes[i, 1] * u[1] + axes[i, 2] * u[2]
            out[i, j] += val
            if i < j:
                out[j, i] += val


@njit(cache=True, nogil=True)
def spatial_pairs_hessian(axes, origins, moved_a, p_a, moved_b, p_b, hess, out):
    """Add ``sum (J_a - J_b)^T h (J_a - J_b)`` of self pairs on a spatial serial chain.

    Args:
        axes: (nq, 3) world unit axis of each joint.
        origins: (nq, 3) world point on each joint's axis [m].
        moved_a: (P,) int64 number of joints moving the first point of each pair.
        p_a: (P, 3) world position of the first point [m].
        moved_b: (P,) int64 number of joints moving the second point.
        p_b: (P, 3) world position of the second point [m].
        hess: (P, 3, 3) Hessian in the relative position ``p_a - p_b`` [J/m^2].
        out: (nq, nq) matrix the Hessian [J/rad^2] is added to.
    """
    nq = axes.shape[0]
    npair = moved_a.shape[0]
    tkey = np.empty(npair, dtype=np.int64)
    e1 = np.zeros((nq + 1, 3, 3))  # block 1 tensors N = [d]x^T h [d]x, by s
    hs = np.empty((3, 3))
    s1 = np.empty((3, 3))
    s2 = np.empty((3, 3))
    s3 = np.empty((3, 3))
    d = np.empty(3)
    q = np.empty(3)
    for x in range(npair):
        ma = min(max(moved_a[x], 0), nq)
        mb = min(max(moved_b[x], 0), nq)
        s = min(ma, mb)
        t = max(ma, mb)
        tkey[x] = t - 1 if t > s else -1
        if s > 0:
            _sym(hess[x], hs)
            for r in range(3):
                d[r] = p_a[x, r] - p_b[x, r]
            _rows_cross(hs, d, s1)  # h [d]x
            _cross_cols(d, s1, s2)  # [d]x h [d]x = -N
            for r in range(3):
                for col in range(3):
                    e1[s, r, col] -= s2[r, col]
    order, start = _order_by(tkey, nq)
    am = np.zeros((nq, 3, 3))
    bm = np.zeros((nq, 3, 3))
    cm = np.zeros((nq, 3, 3))
    ym = np.zeros((nq, 3, 3))  # sum sigma [d]x h
    zm = np.zeros((nq, 3, 3))  # sum sigma [d]x h [q]x
    tail = np.zeros((3, 3))
    step = np.empty(3)
    vb = np.empty((nq, 3))
    vc = np.empty((nq, 3))
    vz = np.empty((nq, 3))
    e1v = np.empty(3)
    for j in range(nq - 1, -1, -1):
        for r in range(3):
            for col in range(3):
                tail[r, col] += e1[j + 1, r, col]
        if j < nq - 1:
            for r in range(3):
                step[r] = origins[j + 1, r] - origins[j, r]
            for s in range(j + 1):
                _shift_moments(am[s], bm[s], cm[s], step, s1, s2, s3)
                _rows_cross(ym[s], step, s1)
                for r in range(3):
                    for col in range(3):
                        zm[s, r, col] += s1[r, col]
        for idx in range(start[j], start[j + 1]):
            x = order[idx]
            ma = min(max(moved_a[x], 0), nq)
            mb = min(max(moved_b[x], 0), nq)
            s = min(ma, mb)
            sigma = 1.0 if ma > mb else -1.0
            _sym(hess[x], hs)
            for r in range(3):
                pt = p_a[x, r] if ma > mb else p_b[x, r]
                q[r] = pt - origins[j, r]
                d[r] = p_a[x, r] - p_b[x, r]
            _add_point_moments(hs, q, am[s], bm[s], cm[s], s1)
            _cross_cols(d, hs, s2)  # [d]x h
            for r in range(3):
                for col in range(3):
                    s2[r, col] *= sigma
                    ym[s, r, col] += s2[r, col]
            _rows_cross(s2, q, s3)  # sigma [d]x h [q]x
            for r in range(3):
                for col in range(3):
                    zm[s, r, col] += s3[r, col]
        aj = axes[j]
        for s in range(j + 1):
            _matvec(bm[s], aj, vb[s], -1.0)
            _matvec(cm[s], aj, vc[s], -1.0)
            _matvec(zm[s], aj, vz[s], -1.0)
        _matvec(tail, aj, e1v, 1.0)
        ztot0 = ztot1 = ztot2 = 0.0
        for s in range(j + 1):
            ztot0 += vz[s, 0]
            ztot1 += vz[s, 1]
            ztot2 += vz[s, 2]
        pb0 = pb1 = pb2 = pc0 = pc1 = pc2 = pz0 = pz1 = pz2 = 0.0
        for i in range(j + 1):
            pb0 += vb[i, 0]
            pb1 += vb[i, 1]
            pb2 += vb[i, 2]
            pc0 += vc[i, 0]
            pc1 += vc[i, 1]
            pc2 += vc[i, 2]
            pz0 += vz[i, 0]
            pz1 += vz[i, 1]
            pz2 += vz[i, 2]
            lx, ly, lz = _cross(
                axes[i, 0], axes[i, 1], axes[i, 2],
                origins[j, 0] - origins[i, 0], origins[j, 1] - origins[i, 1],
                origins[j, 2] - origins[i, 2],
            )
            ai0 = axes[i, 0]
            ai1 = axes[i, 1]
            ai2 = axes[i, 2]
            val = (
                lx * pb0 + ly * pb1 + lz * pb2
                + ai0 * (pc0 + (ztot0 - pz0) + e1v[0])
                + ai1 * (pc1 + (ztot1 - pz1) + e1v[1])
                + ai2 * (pc2 + (ztot2 - pz2) + e1v[2])
            )
            out[i, j] += val
            if i < j:
                out[j, i] += val
