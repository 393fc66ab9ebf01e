"""A point cloud's distance to a link capsule, compiled, through a uniform-grid broad phase.

The cloud (:class:`newtonapf.geometry.points.Points`, kind :data:`~newtonapf.kernels.
layout.POINTS`) is one obstacle: N centres of one radius. Its distance to a capsule is
that of the nearest point's sphere (the reference's, :mod:`newtonapf.geometry.points`).

**The grid.** :func:`pack_cloud` sorts the points by the cell of a uniform grid of
cell size ``h`` (the problem's pair reach, grown when the cloud's box would need too
many cells) over the cloud's bounding box, and stores the sorted points and each cell's
start offset as rows of the hull table (see :mod:`newtonapf.kernels.layout`). A query
with an axis-distance limit ``s`` visits only the cells that overlap the segment's AABB
inflated by ``s``, and skips any cell whose centre is farther than ``s`` (or than the
best distance found so far) plus its half diagonal. A point in an unvisited cell is
farther than ``s`` from the segment, so a nearest point found within ``s`` is the exact
nearest point of the whole cloud.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels import layout as lay

_TINY = 1e-300

MAX_CELLS_PER_POINT = 4
"""The grid has at most ``max(64, 4 N)`` cells; a sparser cloud gets bigger cells."""


def pack_cloud(points: np.ndarray, radius: float, cell: float, start: int,
               row: np.ndarray) -> list[np.ndarray]:
    """The hull rows of one cloud, and its obstacle row's fields (written into ``row``).

    Args:
        points: (N, 3) centres [m]; N may be 0.
        radius: The point radius [m].
        cell: The wanted cell size [m] (> 0), e.g. the pair reach.
        start: The hull table's row where these rows will go.
        row: (WIDTH,) the obstacle's row, filled here.

    Returns:
        The hull row blocks: the N sorted points ``(x, y, z, 0)``, then ``C + 1`` cell
        offsets ``(start, 0, 0, 0)`` (absolute hull rows; cell c's points are the rows
        ``[off[c], off[c + 1])``).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = p.shape[0]
    row[lay.KIND] = lay.POINTS
    row[lay.R_SPHERE] = radius
    if n == 0:
        row[lay.VERTS], row[lay.NVERTS] = start, 0
        row[lay.PLANES], row[lay.NPLANES] = start, 0
        return []
    lo = p.min(axis=0)
    extent = p.max(axis=0) - lo
    h = float(cell)
    cap = max(64, MAX_CELLS_PER_POINT * n)
    while True:
        dims = np.floor(extent / h).astype(np.int64) + 1
        if int(np.prod(dims)) <= cap:
            break
        h *= 1.25
    idx = np.minimum(np.floor((p - lo) / h).astype(np.int64), dims - 1)
    flat = idx[:, 0] + dims[0] * (idx[:, 1] + dims[1] * idx[:, 2])
    order = np.argsort(flat, kind="stable")
    ncell = int(np.prod(dims))
    counts = np.bincount(flat, minlength=ncell)
    offsets = start + np.concatenate(([0], np.cumsum(counts)))
    centre = 0.5 * (p.max(axis=0) + lo)
    row[lay.P:lay.P + 3] = lo
    row[lay.GRID:lay.GRID + 3] = dims
    row[lay.CELL] = h
    row[lay.BSC:lay.BSC + 3] = centre
    row[lay.BSR] = float(np.sqrt(np.max(np.einsum("nd,nd->n", p - centre, p - centre)))) \
        + radius
    row[lay.VERTS], row[lay.NVERTS] = start, n
    row[lay.PLANES], row[lay.NPLANES] = start + n, ncell
    pts = np.column_stack((p[order], np.zeros(n)))
    offs = np.zeros((ncell + 1, 4))
    offs[:, 0] = offsets
    return [pts, offs]


@njit(cache=True, nogil=True, inline="always")
def _span(lo, hi, origin, h, n):
    """(first, last) cell index along one axis overlapping ``[lo, hi]``; first > last if none."""
    i0 = int(np.floor((lo - origin) / h))
    i1 = int(np.floor((hi - origin) / h))
    return max(i0, 0), min(i1, n - 1)


@njit(cache=True, nogil=True)
def nearest(obst, hull, o, ax, ay, az, bx, by, bz, limit):
    """The cloud's point nearest the segment ``[a, b]``, if its axis distance <= ``limit``.

    Returns:
        (s2, k, t): the squared axis distance [m^2] (inf when no point is within
        ``limit``), the point's hull row and its parameter on the segment.
    """
    dx, dy, dz = bx - ax, by - ay, bz - az
    den = max(dx * dx + dy * dy + dz * dz, _TINY)
    ox, oy, oz = obst[o, lay.P], obst[o, lay.P + 1], obst[o, lay.P + 2]
    nx, ny, nz = int(obst[o, lay.GRID]), int(obst[o, lay.GRID + 1]), int(obst[o, lay.GRID + 2])
    h = obst[o, lay.CELL]
    x0, x1 = _span(min(ax, bx) - limit, max(ax, bx) + limit, ox, h, nx)
    y0, y1 = _span(min(ay, by) - limit, max(ay, by) + limit, oy, h, ny)
    z0, z1 = _span(min(az, bz) - limit, max(az, bz) + limit, oz, h, nz)
    off = int(obst[o, lay.PLANES])
    half = 0.5 * np.sqrt(3.0) * h
    best2 = limit * limit
    best = -1
    tbest = 0.0
    for iz in range(z0, z1 + 1):
        cz = oz + (iz + 0.5) * h
        for iy in range(y0, y1 + 1):
            cy = oy + (iy + 0.5) * h
            base = nx * (iy + ny * iz)
            for ix in range(x0, x1 + 1):
                c = base + ix
                k0 = int(hull[off + c, 0])
                k1 = int(hull[off + c + 1, 0])
                if k0 == k1:
                    continue
                cx = ox + (ix + 0.5) * h
                # The cell's lower bound: its centre's axis distance less its half diagonal.
                t = min(max(((cx - ax) * dx + (cy - ay) * dy + (cz - az) * dz) / den, 0.0),
                        1.0)
                ex, ey, ez = ax + t * dx - cx, ay + t * dy - cy, az + t * dz - cz
                gap = np.sqrt(ex * ex + ey * ey + ez * ez) - half
                if gap > 0.0 and gap * gap > best2:
                    continue
                for k in range(k0, k1):
                    px, py, pz = hull[k, 0], hull[k, 1], hull[k, 2]
                    t = min(max(((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / den,
                                0.0), 1.0)
                    ex, ey, ez = ax + t * dx - px, ay + t * dy - py, az + t * dz - pz
                    e2 = ex * ex + ey * ey + ez * ez
                    if e2 <= best2:
                        best2, best, tbest = e2, k, t
    if best < 0:
        return np.inf, -1, 0.0
    return best2, best, tbest


@njit(cache=True, nogil=True)
def brute_nearest(obst, hull, o, ax, ay, az, bx, by, bz):
    """:func:`nearest` over every point, with no limit (the fallback)."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    den = max(dx * dx + dy * dy + dz * dz, _TINY)
    best2, best, tbest = np.inf, -1, 0.0
    v0 = int(obst[o, lay.VERTS])
    for k in range(v0, v0 + int(obst[o, lay.NVERTS])):
        px, py, pz = hull[k, 0], hull[k, 1], hull[k, 2]
        t = min(max(((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / den, 0.0), 1.0)
        ex, ey, ez = ax + t * dx - px, ay + t * dy - py, az + t * dz - pz
        e2 = ex * ex + ey * ey + ez * ez
        if e2 < best2:
            best2, best, tbest = e2, k, t
    return best2, best, tbest


@njit(cache=True, nogil=True)
def cloud_distance(obst, hull, o, ax, ay, az, bx, by, bz, r_link):
    """:func:`newtonapf.kernels.obstacles.obstacle_distance` for a cloud: its nearest sphere.

    The grid is searched within the cell size plus both radii (a pair any caller asks
    about is within the reach the grid was built for), then, if no point is that near,
    over every point.
    """
    r = obst[o, lay.R_SPHERE]
    if int(obst[o, lay.NVERTS]) == 0:
        return np.inf, ax, ay, az, 0.0, 0.0, 1.0, 0.0, ax, ay, az
    s2, k, t = nearest(obst, hull, o, ax, ay, az, bx, by, bz, obst[o, lay.CELL] + r_link + r)
    if k < 0:
        s2, k, t = brute_nearest(obst, hull, o, ax, ay, az, bx, by, bz)
    cx, cy, cz = hull[k, 0], hull[k, 1], hull[k, 2]
    px, py, pz = ax + t * (bx - ax), ay + t * (by - ay), az + t * (bz - az)
    dx, dy, dz = px - cx, py - cy, pz - cz
    s = np.sqrt(dx * dx + dy * dy + dz * dz)
    safe = max(s, _TINY)
    return (s - r_link - r, px, py, pz, dx / safe, dy / safe, dz / safe, 1.0 / safe, cx, cy,
            cz)


@njit(cache=True, nogil=True)
def cloud_rho(obst, hull, o, ax, ay, az, bx, by, bz, r_link, reach, lower):
    """The cloud's surface distance [m], exact below ``reach``, else a lower bound >= reach.

    ``lower`` is the bounding-sphere lower bound (:func:`~newtonapf.kernels.obstacles.
    lower_bound`) [m], returned as it is when at or beyond the reach.
    """
    if int(obst[o, lay.NVERTS]) == 0:
        return np.inf
    if not lower < reach:
        return lower
    r = obst[o, lay.R_SPHERE]
    s2, k, _ = nearest(obst, hull, o, ax, ay, az, bx, by, bz, reach + r_link + r)
    if k < 0:
        return max(lower, reach)
    return np.sqrt(s2) - r_link - r
