"""Distance of one link capsule to one packed obstacle, compiled, with its broad phase.

The conventions are those of the reference obstacle sets
(:mod:`newtonapf.geometry.obstacles`, :mod:`newtonapf.geometry.coal_obstacles`):
``point`` p is on the link's axis, ``other_point`` w is the witness on the obstacle (a
sphere's centre, a capsule's axis point, the surface of a box, mesh hull or half-space),
``normal`` n is the unit vector from the obstacle towards the link, ``rho`` the surface
distance [m] (negative when they overlap) and ``kappa`` the curvature across n with the
witness held fixed: ``1 / |p - w|`` for a vertex or edge witness, 0 on a face.

Which algorithm measures what:

- spheres, capsules and half-spaces: the closed forms of the reference, term for term;
- point clouds: the nearest point's sphere, through a grid (:mod:`newtonapf.kernels.cloud`);
- boxes: the closed form of :mod:`newtonapf.kernels.box`;
- mesh hulls, and every obstacle with a sweep: GJK on support functions
  (:mod:`newtonapf.kernels.gjk`);
- overlapping cores (a box or hull pierced by the link's axis): the exact penetration
  depth and direction of :func:`newtonapf.kernels.gjk.penetration`; the witness pair is
  then the closest pair after pushing the link out along that direction (for a push
  beyond the depth the nearest features are exactly the contact's), moved back.

A box's or hull's face is told from its edges as the reference does: the witness lies on
a facet plane (within ``1e-7 (1 + bounding radius)``) whose normal is the contact normal
(within ``1 - 1e-8``). A swept obstacle's face is one spanned by three or more of the
GJK simplex's core vertices.

**The sweep.** Column ``SWEEP`` of a row holds ``delta`` (3,) [m]; the distance is then
to the obstacle swept along ``[0, delta]``, its Minkowski sum with that segment (support
value ``h(d) + max(0, d . delta)``), e.g. where a moving obstacle will be within a
horizon. A zero sweep costs one comparison.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels.box import segment_box
from newtonapf.kernels.cloud import cloud_distance, cloud_rho
from newtonapf.kernels.geometry import project_point, segment_segment
from newtonapf.kernels.gjk import penetration, segment_core
from newtonapf.kernels.layout import (
    BOX,
    BSC,
    BSR,
    CAPSULE,
    HALFSPACE,
    MARGIN,
    MESH,
    NPLANES,
    NVERTS,
    OFFSET,
    PLANES,
    POINTS,
    R_CAPSULE,
    R_SPHERE,
    ROT,
    SPHERE,
    SWEEP,
    Q,
)
from newtonapf.kernels.support import has_interior, is_swept

_TINY = 1e-300
"""Floor of an axis distance in a normal or a curvature (as the reference)."""


@njit(cache=True, nogil=True, inline="always")
def _to_local(obst, o, x, y, z):
    """``R^T (x, y, z)``: a world vector in obstacle o's frame."""
    return (obst[o, ROT] * x + obst[o, ROT + 3] * y + obst[o, ROT + 6] * z,
            obst[o, ROT + 1] * x + obst[o, ROT + 4] * y + obst[o, ROT + 7] * z,
            obst[o, ROT + 2] * x + obst[o, ROT + 5] * y + obst[o, ROT + 8] * z)


@njit(cache=True, nogil=True)
def _box_core(obst, o, ax, ay, az, bx, by, bz):
    """(dist, tau, wx, wy, wz, overlap): the closed form of a segment and box o."""
    c = (obst[o, 1], obst[o, 2], obst[o, 3])
    h = (obst[o, Q], obst[o, Q + 1], obst[o, Q + 2])
    la = _to_local(obst, o, ax - c[0], ay - c[1], az - c[2])
    ld = _to_local(obst, o, bx - ax, by - ay, bz - az)
    t = segment_box(la, ld, h)
    e2 = 0.0
    w0 = w1 = w2 = 0.0
    for i in range(3):
        p = la[i] + t * ld[i]
        w = min(max(p, -h[i]), h[i])
        e2 += (p - w) * (p - w)
        if i == 0:
            w0 = w
        elif i == 1:
            w1 = w
        else:
            w2 = w
    wx = c[0] + (obst[o, ROT] * w0 + obst[o, ROT + 1] * w1 + obst[o, ROT + 2] * w2)
    wy = c[1] + (obst[o, ROT + 3] * w0 + obst[o, ROT + 4] * w1 + obst[o, ROT + 5] * w2)
    wz = c[2] + (obst[o, ROT + 6] * w0 + obst[o, ROT + 7] * w1 + obst[o, ROT + 8] * w2)
    return np.sqrt(e2), t, wx, wy, wz, e2 == 0.0


@njit(cache=True, nogil=True)
def core_distance(obst, hull, o, ax, ay, az, bx, by, bz):
    """Signed distance of the segment ``[a, b]`` to obstacle o's core (no radii).

    Returns:
        s: ``|p - w|`` [m] apart; minus the penetration depth when the cores overlap.
        px, py, pz: The point p on the segment [m].
        nx, ny, nz: Unit normal from the core towards the segment.
        wx, wy, wz: The witness w on the core's surface [m].
        support: Core vertices spanning the witness's feature (GJK); 0 from the closed
            form of a box.
    """
    dx, dy, dz = bx - ax, by - ay, bz - az
    if int(obst[o, 0]) == POINTS:  # the nearest point (no sweep: a cloud does not move)
        rho, px, py, pz, nx, ny, nz, _, wx, wy, wz = cloud_distance(obst, hull, o, ax, ay, az,
                                                                    bx, by, bz, 0.0)
        return rho, px, py, pz, nx, ny, nz, wx, wy, wz, 1
    closed = int(obst[o, 0]) == BOX and not is_swept(obst, o)
    if closed:
        s, t, wx, wy, wz, overlap = _box_core(obst, o, ax, ay, az, bx, by, bz)
        support = 0
    else:
        s, t, wx, wy, wz, support, overlap = segment_core(obst, hull, o, ax, ay, az, bx, by,
                                                          bz)
    if overlap and has_interior(obst, o):
        depth, nx, ny, nz = penetration(obst, hull, o, ax, ay, az, bx, by, bz)
        if depth < 0.0:
            depth = 0.0
        # Past the depth the pushed-out segment's nearest features are the contact's.
        push = 2.0 * depth + 1e-9
        sx, sy, sz = ax + push * nx, ay + push * ny, az + push * nz
        ex, ey, ez = bx + push * nx, by + push * ny, bz + push * nz
        if closed:
            _, t, wx, wy, wz, _ = _box_core(obst, o, sx, sy, sz, ex, ey, ez)
        else:
            _, t, wx, wy, wz, support, _ = segment_core(obst, hull, o, sx, sy, sz, ex, ey,
                                                        ez)
        return (-depth, ax + t * dx, ay + t * dy, az + t * dz, nx, ny, nz, wx, wy, wz,
                support)
    px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
    ex, ey, ez = px - wx, py - wy, pz - wz
    s = np.sqrt(ex * ex + ey * ey + ez * ez)
    safe = max(s, _TINY)
    return s, px, py, pz, ex / safe, ey / safe, ez / safe, wx, wy, wz, support


@njit(cache=True, nogil=True)
def _on_face(obst, hull, o, wx, wy, wz, nx, ny, nz) -> bool:
    """The reference's face test (``coal_obstacles._CoalConvexSet._is_face``)."""
    kind = int(obst[o, 0])
    lx, ly, lz = _to_local(obst, o, wx - obst[o, 1], wy - obst[o, 2], wz - obst[o, 3])
    mx, my, mz = _to_local(obst, o, nx, ny, nz)
    scale = 1e-7 * (1.0 + obst[o, BSR])
    if kind == BOX:
        w = (lx, ly, lz)
        m = (mx, my, mz)
        for k in range(3):
            for sign in (1.0, -1.0):
                if (abs(sign * w[k] - obst[o, Q + k]) < scale
                        and sign * m[k] > 1.0 - 1e-8):
                    return True
        return False
    r0 = int(obst[o, PLANES])
    for r in range(r0, r0 + int(obst[o, NPLANES])):
        if (abs(hull[r, 0] * lx + hull[r, 1] * ly + hull[r, 2] * lz - hull[r, 3]) < scale
                and hull[r, 0] * mx + hull[r, 1] * my + hull[r, 2] * mz > 1.0 - 1e-8):
            return True
    return False


@njit(cache=True, nogil=True)
def obstacle_distance(obst, hull, o, ax, ay, az, bx, by, bz, r_link):
    """One link capsule (axis ``[a, b]``, radius ``r_link`` [m]) against obstacle o, exactly.

    Returns:
        (rho, px, py, pz, nx, ny, nz, kappa, wx, wy, wz): the surface distance [m], the
        point on the link's axis [m], the unit normal from the obstacle towards it, the
        curvature [1/m] and the witness on the obstacle [m] (see the module docstring).
    """
    kind = int(obst[o, 0])
    if kind == POINTS:
        return cloud_distance(obst, hull, o, ax, ay, az, bx, by, bz, r_link)
    swept = is_swept(obst, o)
    if kind == HALFSPACE:
        nx, ny, nz, d = obst[o, 1], obst[o, 2], obst[o, 3], obst[o, OFFSET]
        if swept:  # {n . x <= d} + [0, delta] = {n . x <= d + max(0, n . delta)}
            d += max(0.0, nx * obst[o, SWEEP] + ny * obst[o, SWEEP + 1]
                     + nz * obst[o, SWEEP + 2])
        ha = (ax * nx + ay * ny + az * nz) - d
        hb = (bx * nx + by * ny + bz * nz) - d
        if hb < ha:
            return (hb - r_link, bx, by, bz, nx, ny, nz, 0.0, bx - hb * nx, by - hb * ny,
                    bz - hb * nz)
        return (ha - r_link, ax, ay, az, nx, ny, nz, 0.0, ax - ha * nx, ay - ha * ny,
                az - ha * nz)
    if kind == SPHERE and not swept:
        cx, cy, cz = obst[o, 1], obst[o, 2], obst[o, 3]
        t = project_point(ax, ay, az, bx, by, bz, cx, cy, cz)
        px = ax + t * (bx - ax)
        py = ay + t * (by - ay)
        pz = az + t * (bz - az)
        dx, dy, dz = px - cx, py - cy, pz - cz
        s = np.sqrt(dx * dx + dy * dy + dz * dz)
        safe = max(s, _TINY)
        return (s - r_link - obst[o, R_SPHERE], px, py, pz, dx / safe, dy / safe, dz / safe,
                1.0 / safe, cx, cy, cz)
    if kind == CAPSULE and not swept:
        s_, t_ = segment_segment(ax, ay, az, bx, by, bz, obst[o, 1], obst[o, 2], obst[o, 3],
                                 obst[o, 4], obst[o, 5], obst[o, 6])
        px = ax + s_ * (bx - ax)
        py = ay + s_ * (by - ay)
        pz = az + s_ * (bz - az)
        qx = obst[o, 1] + t_ * (obst[o, 4] - obst[o, 1])
        qy = obst[o, 2] + t_ * (obst[o, 5] - obst[o, 2])
        qz = obst[o, 3] + t_ * (obst[o, 6] - obst[o, 3])
        dx, dy, dz = px - qx, py - qy, pz - qz
        s = np.sqrt(dx * dx + dy * dy + dz * dz)
        safe = max(s, _TINY)
        return (s - r_link - obst[o, R_CAPSULE], px, py, pz, dx / safe, dy / safe, dz / safe,
                1.0 / safe, qx, qy, qz)
    s, px, py, pz, nx, ny, nz, wx, wy, wz, support = core_distance(
        obst, hull, o, ax, ay, az, bx, by, bz)
    r_obs = 0.0
    if kind == SPHERE:
        r_obs = obst[o, R_SPHERE]
    elif kind == CAPSULE:
        r_obs = obst[o, R_CAPSULE]
    if swept:
        face = support >= 3
    else:
        face = _on_face(obst, hull, o, wx, wy, wz, nx, ny, nz)
    # 1 / |p - w| apart; overlapping, the reference's 1 / max(s, tiny) with s < 0.
    kappa = 0.0 if face else 1.0 / max(s, _TINY)
    return s - r_link - r_obs, px, py, pz, nx, ny, nz, kappa, wx, wy, wz


@njit(cache=True, nogil=True)
def lower_bound(obst, o, ax, ay, az, bx, by, bz, r_link):
    """The bounding-sphere lower bound of a box's, mesh's or cloud's surface distance [m].

    The reference's (``_CoalConvexSet._lower``), in the same order of operations; a
    sweep grows the sphere to cover the swept obstacle.
    """
    mx, my, mz = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
    lx, ly, lz = bx - ax, by - ay, bz - az
    half = 0.5 * np.sqrt(lx * lx + ly * ly + lz * lz)
    cx, cy, cz = obst[o, BSC], obst[o, BSC + 1], obst[o, BSC + 2]
    r = obst[o, BSR]
    if is_swept(obst, o):
        ex, ey, ez = obst[o, SWEEP], obst[o, SWEEP + 1], obst[o, SWEEP + 2]
        cx, cy, cz = cx + 0.5 * ex, cy + 0.5 * ey, cz + 0.5 * ez
        r += 0.5 * np.sqrt(ex * ex + ey * ey + ez * ez)
    dx, dy, dz = mx - cx, my - cy, mz - cz
    return np.sqrt(dx * dx + dy * dy + dz * dz) - (half + r_link) - r


@njit(cache=True, nogil=True)
def obstacle_rho(obst, hull, o, ax, ay, az, bx, by, bz, r_link, reach):
    """The surface distance [m] of :func:`obstacle_distance`, after the broad phase.

    A box or mesh whose bounding-sphere bound is at or beyond ``max(reach, margin)``
    gets that bound, a LOWER bound of its distance (as the reference), so far pairs
    cost a few flops and stay valid clearances for the step check. A cloud is exact
    below ``reach`` and a lower bound at or beyond it (:func:`~newtonapf.kernels.cloud.
    cloud_rho`).
    """
    kind = int(obst[o, 0])
    if kind == POINTS:
        if int(obst[o, NVERTS]) == 0:
            return np.inf
        return cloud_rho(obst, hull, o, ax, ay, az, bx, by, bz, r_link, reach,
                         lower_bound(obst, o, ax, ay, az, bx, by, bz, r_link))
    if kind == BOX or kind == MESH:
        lower = lower_bound(obst, o, ax, ay, az, bx, by, bz, r_link)
        if not lower < max(reach, obst[o, MARGIN]):
            return lower
    return obstacle_distance(obst, hull, o, ax, ay, az, bx, by, bz, r_link)[0]
