"""Brute-force distances for the controller's tests, independent of the library's geometry.

A capsule is a segment with a radius; the distance between two segments is the minimum,
over one segment's parameter, of the textbook point/segment projection distance to the
other. That function of the parameter is convex (the distance from a point moving on a
line to a convex set), so a golden-section search finds its minimum to rounding: no
closest-point formula of the library is used.
"""

from __future__ import annotations

import numpy as np

_GOLD = (np.sqrt(5.0) - 1.0) / 2.0


def point_segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(...,) distance of points c to segments [a, b] by the textbook projection [m]."""
    ab = b - a
    den = np.einsum("...d,...d->...", ab, ab)
    t = np.einsum("...d,...d->...", c - a, ab) / np.where(den > 0, den, 1.0)
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    r = a + t[..., None] * ab - c
    return np.sqrt(np.einsum("...d,...d->...", r, r))


def segment_distance(a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray,
                     iterations: int = 64) -> np.ndarray:
    """(...,) distance between segments [a1, b1] and [a2, b2] (broadcast (..., d)) [m]."""
    a1, b1, a2, b2 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a1, b1, a2, b2)))

    def f(s):
        return point_segment_distance(a2, b2, a1 + s[..., None] * (b1 - a1))

    lo = np.zeros(a1.shape[:-1])
    hi = np.ones(a1.shape[:-1])
    x1 = hi - _GOLD * (hi - lo)
    x2 = lo + _GOLD * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 <= f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x2n = np.where(left, x1, lo + _GOLD * (hi - lo))
        x1n = np.where(left, hi - _GOLD * (hi - lo), x2)
        x1, x2 = x1n, x2n
        f1, f2 = f(x1), f(x2)
    ends = np.minimum(f(np.zeros_like(lo)), f(np.ones_like(lo)))
    return np.minimum(np.minimum(f1, f2), ends)


def link_sphere_distances(seg_a: np.ndarray, seg_b: np.ndarray, link_radii: np.ndarray,
                          centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(L, M) surface distance of every capsule link to every sphere (circle) [m]."""
    d = point_segment_distance(seg_a[:, None], seg_b[:, None], centers[None])
    return d - link_radii[:, None] - np.asarray(radii)[None, :]


def self_distances(seg_a: np.ndarray, seg_b: np.ndarray, link_radii: np.ndarray,
                   pairs: np.ndarray) -> np.ndarray:
    """(P,) surface distance of every self pair of capsule links [m]."""
    i, j = pairs[:, 0], pairs[:, 1]
    d = segment_distance(seg_a[i], seg_b[i], seg_a[j], seg_b[j])
    return d - link_radii[i] - link_radii[j]
