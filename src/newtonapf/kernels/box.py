"""Closest points of a segment and a solid box, in closed form.

In the box's frame the squared distance of ``p(t) = a + t d`` to the box is
``f(t) = sum_i max(0, |p_i(t)| - h_i)^2``: convex and piecewise quadratic, with at most
six breakpoints where ``p_i(t) = +-h_i``. Its slope ``f'(t) / 2 = sum_i d_i psi_i(t)``
(``psi_i`` the excess of coordinate i beyond its slab) is continuous, piecewise linear and
non-decreasing. Between two breakpoints the axes beyond their slabs (the active axes) are
fixed, and the slope is ``alpha + beta t`` with ``alpha = sum d_i (a_i -+ h_i)`` and
``beta = sum d_i^2`` over them; the minimiser on [0, 1] is the root of the first interval
whose slope reaches 0 by its end: exact, no iteration. An interval with ``beta = 0`` (no
active axis moves: the segment exactly parallel to a face, or inside the box) has slope 0
throughout, so it is all minimisers; their middle is taken. Each interval is judged by
its own active set, never by the slope's sign at a breakpoint, which rounding decides.
The box's witness is then ``clamp(p, -h, h)``.

Vectors are 3-tuples, so nothing is allocated.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _next_break(lo, a, d, h):
    """The first breakpoint after ``lo``, or 1."""
    nxt = 1.0
    for i in range(3):
        if d[i] != 0.0:
            for side in (-1.0, 1.0):
                t = (side * h[i] - a[i]) / d[i]
                if t > lo and t < nxt:
                    nxt = t
    return nxt


@njit(cache=True, nogil=True)
def segment_box(a, d, h):
    """The parameter t in [0, 1] of the point of ``a + t d`` nearest the box ``|x_i| <= h_i``.

    Args:
        a: Segment start in the box's frame [m], a 3-tuple.
        d: Segment direction ``b - a`` in the box's frame [m], a 3-tuple.
        h: Half extents [m], > 0, a 3-tuple.

    Returns:
        The minimiser t (the middle of the minimisers when they are not unique).
    """
    lo = 0.0
    flat_lo = -1.0
    flat_hi = -1.0
    root = -1.0
    while True:  # at most seven intervals: hi grows strictly to 1
        hi = _next_break(lo, a, d, h)
        tm = 0.5 * (lo + hi)
        alpha = 0.0
        beta = 0.0
        for i in range(3):
            x = a[i] + tm * d[i]
            if x > h[i]:
                alpha += d[i] * (a[i] - h[i])
                beta += d[i] * d[i]
            elif x < -h[i]:
                alpha += d[i] * (a[i] + h[i])
                beta += d[i] * d[i]
        if beta == 0.0:
            if flat_lo < 0.0:
                flat_lo = lo
            flat_hi = hi
        elif root < 0.0 and alpha + beta * hi >= 0.0:
            root = min(max(-alpha / beta, lo), hi)
        if hi >= 1.0:
            break
        lo = hi
    if flat_lo >= 0.0:
        return 0.5 * (flat_lo + flat_hi)
    return 1.0 if root < 0.0 else root
