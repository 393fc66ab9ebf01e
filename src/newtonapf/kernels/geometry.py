"""Closest points between a segment and a point, and between two segments, compiled.

Scalar, one pair at a time, in 3-D (planar callers pass z = 0, which changes no
rounding); the same case analysis as
:mod:`newtonapf.geometry.segments`, with the same tolerances, so the kernels and the
reference path pick the same closest points.
"""

from __future__ import annotations

from numba import njit

from newtonapf.geometry.segments import _EPS, _TINY

EPS = _EPS
TINY = _TINY


@njit(cache=True, nogil=True, inline="always")
def _clip01(x: float) -> float:
    return min(max(x, 0.0), 1.0)


@njit(cache=True, nogil=True, inline="always")
def project_point(ax, ay, az, bx, by, bz, cx, cy, cz) -> float:
    """Parameter t in [0, 1] of the point of segment ``[a, b]`` closest to ``c``.

    ``(c . ab - a . ab) / |ab|^2``, the reference's order of operations.
    """
    abx, aby, abz = bx - ax, by - ay, bz - az
    cab = cx * abx + cy * aby + cz * abz
    aab = ax * abx + ay * aby + az * abz
    return _clip01((cab - aab) / max(abx * abx + aby * aby + abz * abz, TINY))


@njit(cache=True, nogil=True, inline="always")
def _proj(px, py, pz, ax, ay, az, dx, dy, dz) -> float:
    """Parameter in [0, 1] of the point of ``a + u d`` closest to ``p``."""
    num = (px - ax) * dx + (py - ay) * dy + (pz - az) * dz
    return _clip01(num / max(dx * dx + dy * dy + dz * dz, TINY))


@njit(cache=True, nogil=True, inline="always")
def _gap2(a1x, a1y, a1z, d1x, d1y, d1z, s, a2x, a2y, a2z, d2x, d2y, d2z, t) -> float:
    """``|a1 + s d1 - a2 - t d2|^2``, summed in the reference's order."""
    x = a1x + s * d1x - a2x - t * d2x
    y = a1y + s * d1y - a2y - t * d2y
    z = a1z + s * d1z - a2z - t * d2z
    return x * x + y * y + z * z


@njit(cache=True, nogil=True)
def segment_segment(a1x, a1y, a1z, b1x, b1y, b1z, a2x, a2y, a2z, b2x, b2y, b2z):
    """(s, t): parameters of the closest points of segments ``[a1, b1]`` and ``[a2, b2]``.

    Scalar coordinates; planar callers pass z = 0, which changes no rounding. Same
    algorithm as :func:`newtonapf.geometry.segments.closest_between_segments`, including
    the endpoint candidates of nearly parallel pairs.
    """
    d1x, d1y, d1z = b1x - a1x, b1y - a1y, b1z - a1z
    d2x, d2y, d2z = b2x - a2x, b2y - a2y, b2z - a2z
    rx, ry, rz = a1x - a2x, a1y - a2y, a1z - a2z
    aa = d1x * d1x + d1y * d1y + d1z * d1z
    ee = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    bb = d1x * d2x + d1y * d2y + d1z * d2z
    denom = aa * ee - bb * bb
    general = denom > EPS * aa * ee
    s = (bb * f - c * ee) / denom if general else 0.0
    if not ee > TINY:
        s = -c / max(aa, TINY)
    s = _clip01(s) if aa > TINY else 0.0
    t = (bb * s + f) / max(ee, TINY) if ee > TINY else 0.0
    tc = _clip01(t)
    if t != tc and aa > TINY:
        s = _clip01((bb * tc - c) / max(aa, TINY))
    t = tc
    if (not general) and aa > TINY and ee > TINY:
        best = _gap2(a1x, a1y, a1z, d1x, d1y, d1z, s, a2x, a2y, a2z, d2x, d2y, d2z, t)
        for cand in range(4):
            if cand == 0:
                sc, tk = 0.0, _proj(a1x, a1y, a1z, a2x, a2y, a2z, d2x, d2y, d2z)
            elif cand == 1:
                sc, tk = 1.0, _proj(a1x + d1x, a1y + d1y, a1z + d1z, a2x, a2y, a2z,
                                    d2x, d2y, d2z)
            elif cand == 2:
                sc, tk = _proj(a2x, a2y, a2z, a1x, a1y, a1z, d1x, d1y, d1z), 0.0
            else:
                sc, tk = _proj(a2x + d2x, a2y + d2y, a2z + d2z, a1x, a1y, a1z,
                               d1x, d1y, d1z), 1.0
            dist = _gap2(a1x, a1y, a1z, d1x, d1y, d1z, sc, a2x, a2y, a2z, d2x, d2y, d2z, tk)
            if dist < best:
                best = dist
                s = sc
                t = tk
    return s, t
