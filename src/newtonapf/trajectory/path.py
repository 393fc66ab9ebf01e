"""The verified joint path with its corners rounded, within a set distance of it.

The planner's iterates ``q_0 .. q_T`` are joined by straight joint segments, each proven
clear by the continuous check (:func:`newtonapf.solver.safety.step_is_safe`). That path
has a corner at every iterate, where the joint velocity would have to jump: a robot can
only follow it exactly by stopping at every corner. :class:`BlendedPath` rounds each
corner by a parabola instead, and keeps every point within ``tolerance`` of the
verified path (the Euclidean joint-space distance [rad] to the nearest point of the
polyline):

1. :func:`simplify` drops iterates (Douglas-Peucker) so that the polyline through the
   ones kept stays within ``tolerance / 2`` of the verified one, both ways. Without it a
   tail of tiny converging steps would give tiny, sharp blends and a crawl.
2. At each interior vertex ``V`` with unit directions ``u_in`` and ``u_out``, the blend
   replaces the last ``d`` of the incoming and the first ``d`` of the outgoing segment by
   the quadratic Bezier curve over ``V - d u_in, V, V + d u_out``. Its distance to the
   two segments is at most ``d sin(theta) / 4 <= d |u_out - u_in| / 4``, so
   ``d = min(2 tolerance / |u_out - u_in|, half of each neighbouring segment)`` keeps it
   within ``tolerance / 2``; the Bezier lies in the triangle of its three points, so it
   stays inside any box (joint limits) that holds the vertices.

Along the path parameter ``s`` [rad] (arc length on the straight pieces; a blend takes
``2 d``), every piece is the quadratic ``q(s) = q_p + (s - s_p) dq_p + (s - s_p)^2 ddq_p / 2``,
so ``q`` and ``dq/ds`` are continuous and ``d2q/ds2`` is piecewise constant: zero on the
straight pieces, ``(u_out - u_in) / (2 d)`` on a blend.
"""

from __future__ import annotations

import numpy as np

from newtonapf.geometry.segments import project_points_on_segments

SAME_POINT = 1e-14
"""Joint distance [rad] under which two consecutive iterates are the same point."""

BLEND_INTERVALS = 8
"""Grid intervals of :meth:`BlendedPath.gridpoints` on each blend at least."""

TWIN = 1e-3
"""Size of the grid interval just before each break, a fraction of its piece's spacing."""


def _distances_to_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M,) Euclidean distances of (M, n) points to the segment ``[a, b]``."""
    t, ab, _, _ = project_points_on_segments(a[None, :], b[None, :], points)
    closest = a[None, :] + t[0][:, None] * ab
    return np.linalg.norm(points - closest, axis=1)


def distinct(q: np.ndarray) -> np.ndarray:
    """The rows of ``q`` without consecutive repeats (the path is the same).

    Args:
        q: (K, n) iterates [rad].

    Returns:
        (K', n) iterates, the first and last kept.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return q.copy()
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    keep = np.concatenate([[True], step > SAME_POINT])
    out = q[keep]
    if not keep[-1]:
        out[-1] = q[-1]
    return out


def simplify(q: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the iterates that Douglas-Peucker keeps at ``tolerance``.

    Every dropped iterate is within ``tolerance`` of the segment that replaces it, so
    every point of the original polyline is within ``tolerance`` of the simplified one;
    and, as the original runs from one end of that segment to the other inside its
    ``tolerance`` capsule, every point of the simplified polyline is within
    ``tolerance`` of the original (project both onto the segment).

    Args:
        q: (K, n) iterates [rad], no consecutive repeats.
        tolerance: Joint distance [rad], >= 0.

    Returns:
        (K',) increasing indices into ``q``, the first and last included.
    """
    n = q.shape[0]
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        d = _distances_to_segment(q[i + 1 : j], q[i], q[j])
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.extend([(i, m), (m, j)])
    return np.flatnonzero(keep)


class BlendedPath:
    """A joint path through vertices, its corners rounded by parabolic blends.

    It has the interface toppra's ``AbstractGeometricPath`` asks for (``__call__(s,
    order)``, ``dof``, ``path_interval``), so toppra can time it.

    Args:
        vertices: (K, n) joint-space vertices [rad], no consecutive repeats, K >= 2.
        tolerance: Largest distance [rad] of any blend from the polyline, >= 0
            (0: sharp corners, where the speed must reach 0).

    Attributes:
        vertices: (K, n) the vertices [rad].
        breaks: (P + 1,) path parameter at the start of each piece, and the end [rad].
        origin: (P, n) ``q`` at the start of each piece [rad].
        slope: (P, n) ``dq/ds`` at the start of each piece.
        curvature: (P, n) ``d2q/ds2`` on each piece [1/rad].
        blend: (P,) which pieces are blends.
    """

    def __init__(self, vertices: np.ndarray, tolerance: float) -> None:
        v = np.asarray(vertices, dtype=float)
        if v.ndim != 2 or v.shape[0] < 2:
            raise ValueError("a path needs at least two vertices")
        seg = np.diff(v, axis=0)
        length = np.linalg.norm(seg, axis=1)
        if np.any(length <= SAME_POINT):
            raise ValueError("consecutive vertices must differ (see distinct)")
        u = seg / length[:, None]
        turn = u[1:] - u[:-1]  # (K - 2, n)
        bend = np.linalg.norm(turn, axis=1)
        d = np.where(bend > 0, 4.0 * tolerance / np.where(bend > 0, bend, 1.0), 0.0)
        d = np.minimum(d, 0.5 * np.minimum(length[:-1], length[1:]))
        cut_in = np.concatenate([[0.0], d])  # cut at the start of each segment
        cut_out = np.concatenate([d, [0.0]])  # cut at its end
        origin, slope, curve, size, blend = [], [], [], [], []
        zero = np.zeros(v.shape[1])
        for k in range(seg.shape[0]):
            straight = length[k] - cut_in[k] - cut_out[k]
            if straight > 0:
                origin.append(v[k] + cut_in[k] * u[k])
                slope.append(u[k])
                curve.append(zero)
                size.append(straight)
                blend.append(False)
            if k < seg.shape[0] - 1 and d[k] > 0:
                origin.append(v[k + 1] - d[k] * u[k])
                slope.append(u[k])
                curve.append(turn[k] / (2.0 * d[k]))
                size.append(2.0 * d[k])
                blend.append(True)
        self.vertices = v
        self.origin = np.array(origin)
        self.slope = np.array(slope)
        self.curvature = np.array(curve)
        self.blend = np.array(blend, dtype=bool)
        self.breaks = np.concatenate([[0.0], np.cumsum(size)])

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return int(self.vertices.shape[1])

    @property
    def path_interval(self) -> np.ndarray:
        """(2,) first and last path parameter [rad]."""
        return np.array([0.0, self.breaks[-1]])

    @property
    def length(self) -> float:
        """Path parameter at the end [rad]."""
        return float(self.breaks[-1])

    def piece(self, s: np.ndarray) -> np.ndarray:
        """(M,) the piece holding each path parameter (the later one at a break)."""
        i = np.searchsorted(self.breaks, s, side="right") - 1
        return np.clip(i, 0, self.origin.shape[0] - 1)

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """``q``, ``dq/ds`` or ``d2q/ds2`` at path parameters ``s``.

        Args:
            s: Path parameter(s) [rad], in :attr:`path_interval`.
            order: 0, 1 or 2.

        Returns:
            (M, n) for an array ``s`` of M, (n,) for a scalar.
        """
        scalar = np.ndim(s) == 0
        ss = np.atleast_1d(np.asarray(s, dtype=float))
        i = self.piece(ss)
        h = (ss - self.breaks[i])[:, None]
        if order == 0:
            out = self.origin[i] + h * self.slope[i] + 0.5 * h * h * self.curvature[i]
        elif order == 1:
            out = self.slope[i] + h * self.curvature[i]
        elif order == 2:
            out = self.curvature[i].copy()
        else:
            raise ValueError(f"order must be 0, 1 or 2, got {order}")
        return out[0] if scalar else out

    def gridpoints(self, intervals: int = 1000) -> np.ndarray:
        """Path parameters where toppra enforces the limits: every break, and between.

        Each piece is split evenly, in steps no longer than ``length / intervals``, and a
        blend in at least :data:`BLEND_INTERVALS` steps (its acceleration varies).

        Returns:
            (N + 1,) increasing path parameters [rad], from 0 to :attr:`length`.
        """
        spacing = self.length / intervals
        parts = []
        last = self.origin.shape[0] - 1
        for k in range(last + 1):
            a, b = self.breaks[k], self.breaks[k + 1]
            m = max(BLEND_INTERVALS if self.blend[k] else 1, int(np.ceil((b - a) / spacing)))
            parts.append(np.linspace(a, b, m + 1)[:-1])
            if k < last:
                # toppra reads d2q/ds2 at a grid point from the piece that starts there; the
                # interval that ends at a break would be held to the next piece's curvature.
                # A last, tiny interval leaves the rest of the piece held to its own.
                parts.append([b - TWIN * (b - a) / m])
        parts.append([self.length])
        grid = np.concatenate(parts)
        keep = np.concatenate([[True], np.diff(grid) > 0])
        return grid[keep]


def blended_path(q: np.ndarray, tolerance: float) -> BlendedPath | None:
    """The verified path through iterates ``q``, within ``tolerance`` of it.

    Half the tolerance goes to :func:`simplify`, half to the blends, so every point of
    the result is within ``tolerance`` of the polyline through ``q``.

    Args:
        q: (K, n) iterates [rad].
        tolerance: Joint distance [rad], >= 0.

    Returns:
        The path, or None when the iterates do not move (one distinct point, or a loop
        back to the start within the tolerance).
    """
    v = distinct(q)
    if v.shape[0] < 2:
        return None
    # A path that comes back to its start within the tolerance is simplified to a point.
    kept = distinct(v[simplify(v, 0.5 * tolerance)])
    return BlendedPath(kept, 0.5 * tolerance) if kept.shape[0] >= 2 else None
