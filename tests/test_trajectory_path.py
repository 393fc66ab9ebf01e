"""The rounded path of a timed plan: its bound to the verified polyline, and its derivatives.

Distances are measured here by brute force (every sample against every segment, with
the projection written out), not with the module's own helpers.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from newtonapf.trajectory.path import BlendedPath, blended_path, distinct, simplify


def polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(M,) distance of each point to the polyline through ``vertices``, brute force."""
    best = np.full(points.shape[0], np.inf)
    for a, b in zip(vertices[:-1], vertices[1:], strict=True):
        ab = b - a
        den = float(ab @ ab)
        t = np.zeros(points.shape[0]) if den == 0 else np.clip((points - a) @ ab / den, 0, 1)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return best


def dense(path: BlendedPath, per_piece: int = 40) -> np.ndarray:
    """Path parameters covering every piece evenly, its ends included."""
    parts = [np.linspace(a, b, per_piece) for a, b in zip(path.breaks[:-1], path.breaks[1:],
                                                          strict=True)]
    return np.concatenate(parts)


polylines = st.builds(
    lambda seed, k, n, scale: np.random.default_rng(seed).normal(size=(k, n)) * scale,
    st.integers(0, 2**32 - 1), st.integers(2, 12), st.integers(1, 7),
    st.sampled_from([1e-3, 0.05, 0.5]),
)


@settings(max_examples=60, deadline=None)
@given(q=polylines, tol=st.sampled_from([0.0, 1e-4, 1e-3, 1e-2, 0.1]))
def test_every_point_of_the_rounded_path_is_within_tolerance_of_the_polyline(
    q: np.ndarray, tol: float
) -> None:
    path = blended_path(q, tol)
    assert path is not None
    x = path(dense(path))
    assert polyline_distance(x, q).max() <= tol + 1e-12
    # It starts and ends where the iterates do, and stays in the box of the vertices
    # (the joint limits hold a path whose vertices they hold).
    assert np.linalg.norm(path(0.0) - q[0]) <= 1e-12
    assert np.linalg.norm(path(path.length) - q[-1]) <= 1e-12
    assert np.all(x >= q.min(axis=0) - 1e-12) and np.all(x <= q.max(axis=0) + 1e-12)


@settings(max_examples=40, deadline=None)
@given(q=polylines, tol=st.sampled_from([1e-4, 1e-3, 1e-2, 0.1]))
def test_simplify_keeps_the_polylines_within_tolerance_both_ways(
    q: np.ndarray, tol: float
) -> None:
    v = distinct(q)
    kept = v[simplify(v, tol)]
    # Every original point near the simplified polyline, and every simplified point near
    # the original: sampled along each, Hausdorff both ways.
    t = np.linspace(0, 1, 30)[:, None]
    along_v = np.concatenate([a + t * (b - a) for a, b in zip(v[:-1], v[1:], strict=True)])
    along_k = np.concatenate([a + t * (b - a) for a, b in zip(kept[:-1], kept[1:],
                                                              strict=True)])
    assert polyline_distance(along_v, kept).max() <= tol + 1e-12
    assert polyline_distance(along_k, v).max() <= tol + 1e-12
    np.testing.assert_array_equal(kept[0], v[0])
    np.testing.assert_array_equal(kept[-1], v[-1])


def test_simplify_drops_collinear_iterates_and_keeps_a_real_corner() -> None:
    line = np.linspace([0.0, 0.0, 0.0], [1.0, 2.0, -1.0], 50)
    assert simplify(line, 1e-9).tolist() == [0, 49]
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert simplify(corner, 0.1).tolist() == [0, 1, 2]
    assert simplify(corner, 0.8).tolist() == [0, 2]  # the corner is 0.707 from the chord


@pytest.mark.parametrize("seed", range(5))
def test_derivatives_agree_with_finite_differences_and_are_continuous(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = np.cumsum(rng.normal(size=(8, 7)) * 0.3, axis=0)
    path = blended_path(q, 0.05)
    assert path is not None and path.blend.any()
    s = rng.uniform(0, path.length, 200)
    h = 1e-6
    s = np.clip(s, h, path.length - h)
    # Away from breaks (where d2q/ds2 jumps), central differences of q and dq/ds.
    i_minus, i_plus = path.piece(s - h), path.piece(s + h)
    inside = i_minus == i_plus
    fd1 = (path(s + h) - path(s - h)) / (2 * h)
    fd2 = (path(s + h, 1) - path(s - h, 1)) / (2 * h)
    np.testing.assert_allclose(fd1[inside], path(s, 1)[inside], atol=1e-7)
    np.testing.assert_allclose(fd2[inside], path(s, 2)[inside], atol=1e-5)
    # q and dq/ds are continuous across every break: the blends are tangent.
    b = path.breaks[1:-1]
    for order in (0, 1):
        left = path(b - 1e-9, order)
        right = path(b, order)
        np.testing.assert_allclose(left, right, atol=1e-7)


def test_a_blend_turns_from_one_direction_to_the_other() -> None:
    q = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    path = BlendedPath(q, 0.01)
    assert path.blend.tolist() == [False, True, False]
    # d = 4 tol / |u_out - u_in| = 0.04 / sqrt(2); the blend spans 2 d of path.
    d = 0.04 / np.sqrt(2)
    np.testing.assert_allclose(np.diff(path.breaks), [1 - d, 2 * d, 1 - d])
    np.testing.assert_allclose(path(path.breaks[1], 1), [1.0, 0.0])
    np.testing.assert_allclose(path(path.breaks[2], 1), [0.0, 1.0], atol=1e-12)
    # Its midpoint, the farthest from the two segments, is d sin(90 deg) / 4 from them.
    mid = path(0.5 * (path.breaks[1] + path.breaks[2]))
    assert polyline_distance(mid[None, :], q)[0] == pytest.approx(d / 4, rel=1e-9)


def test_no_motion_gives_no_path() -> None:
    q = np.tile([0.3, -0.2], (5, 1))
    assert blended_path(q, 1e-3) is None
    # Out and back to the start within the tolerance: still no motion.
    there_and_back = np.array([[0.3, -0.2], [0.3004, -0.2], [0.3, -0.2]])
    assert blended_path(there_and_back, 1e-3) is None
    assert blended_path(there_and_back, 1e-4) is not None


def test_gridpoints_include_every_break_and_a_twin_before_it() -> None:
    q = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    path = BlendedPath(q, 0.01)
    grid = path.gridpoints(100)
    assert grid[0] == 0.0 and grid[-1] == path.length
    assert np.all(np.diff(grid) > 0)
    for b in path.breaks[1:-1]:
        k = int(np.argmin(np.abs(grid - b)))
        assert grid[k] == b
        # The interval that ends at the break is tiny: the rest of the piece is held to
        # the piece's own curvature (toppra reads a break's curvature from the next one).
        assert 0 < grid[k] - grid[k - 1] < 1e-4


@pytest.mark.parametrize(("offset", "kept"), [(0.4, 2), (0.6, 3)])
def test_half_the_tolerance_goes_to_simplify(offset, kept) -> None:
    tol = 1e-2
    q = np.array([[0.0, 0.0], [1.0, offset * tol], [2.0, 0.0]])
    path = blended_path(q, tol)
    assert path is not None and path.vertices.shape[0] == kept


def test_half_the_tolerance_goes_to_the_blends() -> None:
    tol = 1e-2
    q = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    path = blended_path(q, tol)
    # A right-angle blend within tol / 2 comes d sin(90 deg) / 4 = (tol / 2) / sqrt(2)
    # from its two segments, at its midpoint.
    x = path(np.linspace(0.0, path.length, 20001))
    assert polyline_distance(x, q).max() == pytest.approx(0.5 * tol / np.sqrt(2), rel=1e-6)
