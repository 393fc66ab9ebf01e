"""Vectorised closest points between segments and points, in 2-D or 3-D.

A link is the segment ``[a, b]`` (its capsule's axis); radii are handled by the
callers, which subtract them from the axis distance. All functions broadcast over
leading axes and never loop in Python.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12
"""Relative tolerance for parallel segments."""

_TINY = 1e-30
"""Squared length [m^2] below which a segment is a point."""


def project_points_on_segments(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where every point projects onto every segment, from scalar products only.

    No (L, M, d) temporary is formed, so this is the hot path of point obstacles.

    Args:
        a: (L, d) segment starts [m].
        b: (L, d) segment ends [m].
        c: (M, d) points [m].

    Returns:
        t: (L, M) parameter in [0, 1] of the closest point, ``p = a + t (b - a)``.
        ab: (L, d) segment vectors ``b - a`` [m].
        den: (L, 1) squared segment lengths [m^2] (floored for zero-length segments).
        ac_ab: (M, L) ``(c - a) . ab`` [m^2].
    """
    ab = b - a
    den = np.maximum(np.einsum("ld,ld->l", ab, ab), _TINY)[:, None]
    ac_ab = c @ ab.T - np.einsum("ld,ld->l", a, ab)[None, :]
    # A zero-length segment is a point: t = 0 there.
    t = np.clip(ac_ab.T / den, 0.0, 1.0)
    return t, ab, den, ac_ab


def closest_on_segments_to_points(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of every segment to every point.

    Args:
        a: (L, d) segment starts [m].
        b: (L, d) segment ends [m].
        c: (M, d) points [m].

    Returns:
        t: (L, M) parameter in [0, 1] of the closest point, ``p = a + t (b - a)``.
        p: (L, M, d) closest points on the segments [m].
    """
    t, ab, _, _ = project_points_on_segments(a, b, c)
    return t, a[:, None, :] + t[:, :, None] * ab[:, None, :]


def closest_between_segments(
    a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closest points between pairs of segments, pair by pair.

    Exact for parallel and nearly parallel, degenerate and intersecting segments (the
    distance is then 0).

    Args:
        a1: (P, d) starts of the first segments [m].
        b1: (P, d) ends of the first segments [m].
        a2: (P, d) starts of the second segments [m].
        b2: (P, d) ends of the second segments [m].

    Returns:
        s: (P,) parameters on the first segments, in [0, 1].
        t: (P,) parameters on the second segments, in [0, 1].
        p1: (P, d) closest points on the first segments [m].
        p2: (P, d) closest points on the second segments [m].
    """
    d1 = b1 - a1
    d2 = b2 - a2
    r = a1 - a2
    aa = np.einsum("pd,pd->p", d1, d1)
    ee = np.einsum("pd,pd->p", d2, d2)
    f = np.einsum("pd,pd->p", d2, r)
    c = np.einsum("pd,pd->p", d1, r)
    bb = np.einsum("pd,pd->p", d1, d2)
    denom = aa * ee - bb * bb
    # Unconstrained minimiser along segment 1. Parallel segments: any s is as good, take
    # 0. A degenerate second segment is a point: project onto segment 1.
    general = denom > _EPS * aa * ee
    s = np.where(general, (bb * f - c * ee) / np.where(general, denom, 1.0), 0.0)
    s = np.where(ee > _TINY, s, -c / np.maximum(aa, _TINY))
    s = np.where(aa > _TINY, np.clip(s, 0.0, 1.0), 0.0)
    # Best t for that s, then clamp t and recompute s for the clamped t.
    t = np.where(ee > _TINY, (bb * s + f) / np.maximum(ee, _TINY), 0.0)
    t_clamped = np.clip(t, 0.0, 1.0)
    s = np.where(
        (t != t_clamped) & (aa > _TINY),
        np.clip((bb * t_clamped - c) / np.maximum(aa, _TINY), 0.0, 1.0),
        s,
    )
    t = t_clamped
    # Nearly parallel pairs take the branch above, which can miss the best point by
    # about length x angle. Their minimum is attained at an endpoint of one segment, so
    # compare with the four endpoint-to-segment distances and keep the closest: every
    # candidate is a real point pair, so the result is exact in both regimes.
    near_parallel = ~general & (aa > _TINY) & (ee > _TINY)
    if near_parallel.any():
        i = np.nonzero(near_parallel)[0]
        s, t = s.copy(), t.copy()
        best = _sq(a1[i] + s[i, None] * d1[i] - a2[i] - t[i, None] * d2[i])
        for s_end, t_end in _endpoint_candidates(a1[i], d1[i], a2[i], d2[i]):
            dist = _sq(a1[i] + s_end[:, None] * d1[i] - a2[i] - t_end[:, None] * d2[i])
            better = dist < best
            best = np.where(better, dist, best)
            s[i] = np.where(better, s_end, s[i])
            t[i] = np.where(better, t_end, t[i])
    p1 = a1 + s[:, None] * d1
    p2 = a2 + t[:, None] * d2
    return s, t, p1, p2


def _sq(v: np.ndarray) -> np.ndarray:
    return np.einsum("pd,pd->p", v, v)


def _project(p: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Parameter in [0, 1] of the point of segment ``a + u d`` closest to ``p``."""
    return np.clip(np.einsum("pd,pd->p", p - a, d) / np.maximum(_sq(d), _TINY), 0.0, 1.0)


def _endpoint_candidates(a1, d1, a2, d2):
    """(s, t) of each endpoint of one segment paired with its closest point on the other."""
    zero, one = np.zeros(a1.shape[0]), np.ones(a1.shape[0])
    yield zero, _project(a1, a2, d2)
    yield one, _project(a1 + d1, a2, d2)
    yield _project(a2, a1, d1), zero
    yield _project(a2 + d2, a1, d1), one
