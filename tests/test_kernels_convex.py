"""The compiled convex obstacles: boxes (closed form), mesh hulls (GJK), penetration depths
and sweeps, against coal, brute force, each other, and the reference path."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces, Meshes
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.kernels import layout
from newtonapf.kernels.obstacle_pack import ObstaclePacker, edge_directions
from newtonapf.kernels.obstacles import lower_bound, obstacle_distance, obstacle_rho
from test_coal_obstacles import coal, coal_capsule, write_cube

TOL = 1e-9
NORMAL_TOL = 1e-8
"""Unit normals of penetrating pairs against coal's EPA, which stops at its own
tolerance: 1.2e-9 was seen once over a whole-suite run."""
"""The issue's bar on distances and witness points [m]."""


def packed(*groups):
    """(obst, hull) of obstacle groups, as the kernels see them."""
    packer = ObstaclePacker(groups)
    return packer.rows(groups), packer.hull


def measure(obst, hull, o, a, b, r):
    """obstacle_distance as arrays: rho, point, normal, kappa, witness."""
    out = obstacle_distance(obst, hull, o, *map(float, a), *map(float, b), float(r))
    return (out[0], np.array(out[1:4]), np.array(out[4:7]), out[7], np.array(out[8:11]))


def coal_pair(a, b, r, shape, tf):
    """coal's distance, nearest points and normal (from the link to the obstacle)."""
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.gjk_tolerance = 1e-10
    d = coal.distance(*coal_capsule(a, b, r), shape, tf, req, res)
    return (d, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()),
            np.array(res.normal))


def rotation(rng):
    return pin.exp3(rng.normal(size=3))


def write_hull(path, pts):
    """An OBJ of the convex hull of pts (scipy's triangles)."""
    tri = ConvexHull(pts).simplices
    path.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in pts.tolist())
                    + "".join(f"f {i + 1} {j + 1} {k + 1}\n" for i, j, k in tri))
    return path


def near_segment(rng, center, size):
    """A random link segment and radius around an obstacle of the given size [m]."""
    a = center + rng.uniform(-1.6, 1.6, 3) * size
    b = a + rng.normal(0.0, 0.8, 3) * size
    return a, b, rng.uniform(0.0, 0.05)


def check_against_coal(obst, hull, o, a, b, r, shape, tf, worst):
    """Distances, witnesses and normals of one pair against coal; worst errors in place."""
    rho, p, n, _, w = measure(obst, hull, o, a, b, r)
    d, p1, p2, n12 = coal_pair(a, b, r, shape, tf)
    if d > 0:
        worst["apart"] = max(worst["apart"], abs(rho - d))
        worst["witness"] = max(worst["witness"], np.abs(w - p2).max())
        # coal's point is on the capsule's surface; ours is on its axis.
        worst["point"] = max(worst["point"], np.abs(p - r * n - p1).max())
    else:
        worst["deep"] = max(worst["deep"], abs(rho - d))
        worst["normal"] = max(worst["normal"], np.abs(n + n12).max())
        worst["count"] += 1


# -- boxes: closed form against coal ---------------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
def test_boxes_match_coal_at_random_poses(seed):
    rng = np.random.default_rng(seed)
    m = 6
    centers = rng.uniform(-0.5, 0.5, (m, 3))
    half = rng.uniform(0.03, 0.3, (m, 3))
    rots = np.stack([rotation(rng) for _ in range(m)])
    boxes = Boxes(centers, half, rots)
    obst, hull = packed(boxes)
    worst = dict(apart=0.0, witness=0.0, point=0.0, deep=0.0, normal=0.0, count=0)
    for _ in range(300):
        o = int(rng.integers(m))
        a, b, r = near_segment(rng, centers[o], half[o].max())
        check_against_coal(obst, hull, o, a, b, r, coal.Box(*(2 * half[o])),
                           coal.Transform3s(rots[o], centers[o]), worst)
    assert worst["count"] > 10  # penetrating pairs were drawn
    for key in ("apart", "witness", "point", "deep", "normal"):
        assert worst[key] < (NORMAL_TOL if key == "normal" else TOL), (key, worst[key])


def box_frame(rng):
    """A rotated, displaced box and the map of its local coordinates to the world."""
    h = rng.uniform(0.1, 0.3, 3)
    rot, c = rotation(rng), rng.uniform(-0.5, 0.5, 3)
    return h, rot, c, (lambda x: c + rot @ np.asarray(x, dtype=float))


@pytest.mark.parametrize("seed", range(4))
def test_box_near_degenerate_cases(seed):
    """Parallel to a face, along and across an edge, an end over a face: exact values."""
    rng = np.random.default_rng(seed)
    h, rot, c, world = box_frame(rng)
    obst, hull = packed(Boxes([c], [h], [rot]))
    g, r = rng.uniform(0.01, 0.1), rng.uniform(0.0, 0.03)
    x0, y0 = rng.uniform(-0.9, 0.9, 2) * h[:2]
    cases = {
        # Parallel to the top face, over it; then overhanging both sides (flat minimum).
        "face-parallel": ([x0, y0, h[2] + g], [x0 + 0.1 * h[0], y0 - 0.1 * h[1], h[2] + g],
                          g),
        "face-overhang": ([-3 * h[0], y0, h[2] + g], [3 * h[0], y0, h[2] + g], g),
        # Parallel to the edge x = h0, z = h2, beyond it.
        "edge-parallel": ([h[0] + g, -2 * h[1], h[2] + 0.5 * g],
                          [h[0] + g, 2 * h[1], h[2] + 0.5 * g], np.hypot(g, 0.5 * g)),
        # One end over the face, pointing away from it.
        "end-over-face": ([x0, y0, h[2] + g], [x0 + 0.05, y0 - 0.02, h[2] + g + 0.3], g),
    }
    for name, (la, lb, expect) in cases.items():
        a, b = world(la), world(lb)
        rho, p, n, kappa, w = measure(obst, hull, 0, a, b, r)
        assert rho == pytest.approx(expect - r, abs=1e-12), name
        np.testing.assert_allclose(np.linalg.norm(p - w), expect, atol=1e-12)
        lw = rot.T @ (w - c)  # the witness is on the box's surface
        assert np.all(np.abs(lw) <= h + 1e-12) and np.any(np.abs(np.abs(lw) - h) < 1e-12)
        ab = b - a
        t = (p - a) @ ab / (ab @ ab)
        np.testing.assert_allclose(p, a + t * ab, atol=1e-12)  # on the axis
        assert (kappa == 0.0) == name.startswith(("face", "end")), name
        d, *_ = coal_pair(a, b, r, coal.Box(*(2 * h)), coal.Transform3s(rot, c))
        assert rho == pytest.approx(d, abs=TOL), name
    # Exactly parallel (an axis-aligned box), the flat minimum is taken in its middle.
    la, lb = (np.array(x) for x in cases["face-overhang"][:2])
    aligned, _ = packed(Boxes([c], [h]))
    _, p, _, _, w = measure(aligned, hull, 0, c + la, c + lb + [0.2 * h[0], 0.0, 0.0], r)
    # x runs over [-3 h0, 3.2 h0]; it is over the face for x in [-h0, h0].
    np.testing.assert_allclose(p - c, [0.0, y0, h[2] + g], atol=1e-12)
    np.testing.assert_allclose(w - c, [0.0, y0, h[2]], atol=1e-12)
    # Skew across an edge: the witness is on the edge, as coal finds it.
    for _ in range(20):
        u, v = rng.uniform(0.01, 0.1, 2)
        mid = np.array([h[0] + u, rng.uniform(-0.8, 0.8) * h[1], h[2] + v])
        d = rng.normal(size=3)
        d -= (d @ [v, 0.0, -u]) / (u * u + v * v) * np.array([v, 0.0, -u])  # keep it skew
        a, b = world(mid - 0.2 * d), world(mid + 0.2 * d)
        rho, p, n, kappa, w = measure(obst, hull, 0, a, b, r)
        dc, _, p2, _ = coal_pair(a, b, r, coal.Box(*(2 * h)), coal.Transform3s(rot, c))
        if dc > 0:
            assert rho == pytest.approx(dc, abs=TOL)
            np.testing.assert_allclose(w, p2, atol=TOL)


# -- mesh hulls: GJK against coal and against the box's closed form ------------------------------


@pytest.fixture(scope="module")
def hulls(tmp_path_factory):
    """Four random convex hulls of 8 to 68 points, rotated and placed."""
    rng = np.random.default_rng(7)
    d = tmp_path_factory.mktemp("hulls")
    files = [write_hull(d / f"h{k}.obj", rng.normal(size=(8 + 20 * k, 3))
                        * rng.uniform(0.05, 0.3, 3)) for k in range(4)]
    return Meshes(files, rng.uniform(-0.5, 0.5, (4, 3)),
                  np.stack([rotation(rng) for _ in range(4)]))


@pytest.mark.parametrize("seed", range(2))
def test_meshes_match_coal_at_random_poses(seed, hulls):
    rng = np.random.default_rng(seed)
    obst, hull = packed(hulls)
    worst = dict(apart=0.0, witness=0.0, point=0.0, deep=0.0, normal=0.0, count=0)
    centres, radii = hulls.bounding_spheres()
    for _ in range(300):
        o = int(rng.integers(hulls.count))
        a, b, r = near_segment(rng, centres[o], radii[o])
        check_against_coal(obst, hull, o, a, b, r, hulls._shapes[o], hulls._tf[o], worst)
    assert worst["count"] > 10
    for key in ("apart", "witness", "point", "deep", "normal"):
        assert worst[key] < (NORMAL_TOL if key == "normal" else TOL), (key, worst[key])


def test_mesh_of_a_box_equals_the_box_closed_form(tmp_path):
    """GJK on the 8 corners and the closed form: two algorithms, one answer."""
    rng = np.random.default_rng(3)
    rot, c, scale = rotation(rng), np.array([0.1, -0.2, 0.3]), np.array([0.4, 0.6, 0.2])
    mesh = Meshes([write_cube(tmp_path / "cube.obj")], [c], [rot], scale=scale)
    box = Boxes([c], [0.5 * scale], [rot])
    obst, hull = packed(mesh, box)
    deep = 0
    for _ in range(400):
        a, b, r = near_segment(rng, c, 0.4)
        got = [measure(obst, hull, o, a, b, r) for o in (0, 1)]
        assert got[0][0] == pytest.approx(got[1][0], abs=1e-12)
        for k in (1, 2, 4):  # point, normal, witness
            np.testing.assert_allclose(got[0][k], got[1][k], atol=1e-9)
        assert (got[0][3] == 0.0) == (got[1][3] == 0.0)
        deep += got[0][0] < -r
    assert deep > 10


def test_edge_directions_of_a_cube_are_its_three_axes(tmp_path):
    mesh = Meshes([write_cube(tmp_path / "cube.obj")])
    pts, _, _, tris = mesh.hulls[0]
    dirs = edge_directions(pts, tris)
    cos = np.abs(dirs @ dirs.T)
    assert np.all(cos[~np.eye(len(dirs), dtype=bool)] < 1 - 1e-9)  # one per line
    for e in np.eye(3):  # the cube's axes are among them
        assert np.isclose(np.abs(dirs @ e).max(), 1.0)
    for i, j in ((0, 1), (1, 2), (2, 0)):  # and every triangle edge is one of them
        u = pts[tris[:, j]] - pts[tris[:, i]]
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        assert np.allclose(np.abs(u @ dirs.T).max(axis=1), 1.0)


# -- penetration ------------------------------------------------------------------------------


def test_penetration_depth_of_a_segment_inside_a_box():
    """Deep inside, the depth is to the nearest face, along its normal."""
    obst, hull = packed(Boxes([[0.0, 0.0, 0.0]], [[0.5, 0.3, 0.2]]))
    a, b = np.array([-0.1, 0.05, 0.12]), np.array([0.1, 0.05, 0.12])
    rho, p, n, kappa, w = measure(obst, hull, 0, a, b, 0.01)
    assert rho == pytest.approx(-(0.2 - 0.12) - 0.01, abs=1e-15)
    np.testing.assert_allclose(n, [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(w, p + [0.0, 0.0, 0.08], atol=1e-15)
    assert kappa == 0.0 and abs(p[0]) <= 0.1 + 1e-15


# -- sweeps ------------------------------------------------------------------------------------


def with_sweep(obst, o, delta):
    out = obst.copy()
    out[o, layout.SWEEP:layout.SWEEP + 3] = delta
    return out


@pytest.mark.parametrize("seed", range(3))
def test_swept_sphere_is_the_capsule_of_its_path(seed):
    rng = np.random.default_rng(seed)
    c, rs = rng.uniform(-0.3, 0.3, 3), rng.uniform(0.0, 0.1)
    delta = rng.normal(0.0, 0.3, 3)
    obst, hull = packed(Spheres(c[None], [rs]))
    obst = with_sweep(obst, 0, delta)
    for _ in range(100):
        a, b, r = near_segment(rng, c, 0.3)
        rho, p, n, kappa, w = measure(obst, hull, 0, a, b, r)
        _, _, p1, p2 = closest_between_segments(a[None], b[None], c[None], (c + delta)[None])
        s = np.linalg.norm(p1 - p2)
        assert rho == pytest.approx(s - r - rs, abs=1e-12)
        assert kappa == pytest.approx(1.0 / np.linalg.norm(p - w), rel=1e-9)
        if s > 1e-6:
            np.testing.assert_allclose(p, p1[0], atol=1e-9)
            np.testing.assert_allclose(w, p2[0], atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_swept_box_is_the_hull_of_its_16_corners(seed):
    rng = np.random.default_rng(seed)
    h, rot, c, _ = box_frame(rng)
    delta = rng.normal(0.0, 0.3, 3)
    box = Boxes([c], [h], [rot])
    packer = ObstaclePacker([box])
    obst, hull = packer.rows([box], sweeps=delta[None]), packer.hull
    corners = c + np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) \
        * h @ rot.T
    pts = coal.StdVec_Vec3s()
    for p in np.concatenate((corners, corners + delta)):
        pts.append(p)
    swept = coal.ConvexBase.convexHull(pts, False, "Qt")
    worst = dict(apart=0.0, witness=0.0, point=0.0, deep=0.0, normal=0.0, count=0)
    for _ in range(200):
        a, b, r = near_segment(rng, c + 0.5 * delta, h.max() + 0.5 * np.linalg.norm(delta))
        check_against_coal(obst, hull, 0, a, b, r, swept, coal.Transform3s(), worst)
    assert worst["count"] > 5
    for key in ("apart", "witness", "point", "deep", "normal"):
        assert worst[key] < (NORMAL_TOL if key == "normal" else TOL), (key, worst[key])


def every_kind(rng, tmp_path):
    """One obstacle of each kind near the origin, packed."""
    hull_file = write_hull(tmp_path / "h.obj", rng.normal(size=(12, 3)) * 0.15)
    groups = (Spheres(rng.uniform(-0.2, 0.2, (1, 3)), [0.05]),
              Capsules([[-0.1, 0.0, 0.0]], [[0.1, 0.1, 0.0]], [0.03]),
              HalfSpaces([[0.0, 0.0, 1.0]], [-0.3]),
              Boxes([[0.0, 0.1, 0.0]], [[0.1, 0.15, 0.08]], [rotation(rng)]),
              Meshes([hull_file], [[0.05, 0.0, -0.05]], [rotation(rng)]))
    return groups, *packed(*groups)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_sweep_is_the_nearest_of_the_translated_obstacles(tmp_path_factory, seed):
    """Apart, d(swept) = min over s in [0, 1] of d(obstacle + s delta), for every kind.

    Each translate's distance is 1-Lipschitz in s |delta|, so a grid of k values brackets
    the minimum to |delta| / (2 (k - 1)). Overlapping, the swept obstacle (a superset of
    every translate) is only ever nearer.
    """
    rng = np.random.default_rng(seed)
    _, obst, hull = every_kind(rng, tmp_path_factory.mktemp("sweep"))
    delta = rng.normal(0.0, 0.2, 3)
    k = 201
    a, b, r = near_segment(rng, np.zeros(3), 0.3)
    for o in range(obst.shape[0]):
        swept = measure(with_sweep(obst, o, delta), hull, o, a, b, r)[0]
        moved = []
        for s in np.linspace(0.0, 1.0, k):
            shifted = obst.copy()
            shifted[o, layout.P:layout.P + 3] += s * delta
            if int(obst[o, 0]) == layout.CAPSULE:
                shifted[o, layout.Q:layout.Q + 3] += s * delta
            if int(obst[o, 0]) == layout.HALFSPACE:  # the plane moves along its normal
                shifted[o, layout.P:layout.P + 3] = obst[o, layout.P:layout.P + 3]
                shifted[o, layout.OFFSET] += s * delta @ obst[o, layout.P:layout.P + 3]
            moved.append(measure(shifted, hull, o, a, b, r)[0])
        grid = min(moved)
        # A superset is never farther; apart, the swept set is the union of the translates.
        assert swept <= grid + 1e-12
        kind = int(obst[o, 0])
        r_obs = obst[o, layout.R_SPHERE if kind == layout.SPHERE else layout.R_CAPSULE] \
            if kind in (layout.SPHERE, layout.CAPSULE) else 0.0
        if swept + r + r_obs > 0.0:  # overlapping, the sweep's depth exceeds the translates'
            assert grid - np.linalg.norm(delta) / (2 * (k - 1)) - 1e-12 <= swept


# -- properties -------------------------------------------------------------------------------


def surface_samples(rng, obst, hull, o, k=1500):
    """(k, 3) points on the surface of box or mesh o (faces sampled uniformly per face)."""
    rot = obst[o, layout.ROT:layout.ROT + 9].reshape(3, 3)
    p = obst[o, layout.P:layout.P + 3]
    if int(obst[o, 0]) == layout.BOX:
        h = obst[o, layout.Q:layout.Q + 3]
        x = rng.uniform(-1.0, 1.0, (k, 3)) * h
        axis = rng.integers(3, size=k)
        x[np.arange(k), axis] = np.where(rng.uniform(size=k) < 0.5, -1.0, 1.0) * h[axis]
    else:
        v0, nv = int(obst[o, layout.VERTS]), int(obst[o, layout.NVERTS])
        verts = hull[v0:v0 + nv, :3]
        tri = ConvexHull(verts).simplices[rng.integers(len(ConvexHull(verts).simplices),
                                                       size=k)]
        u = rng.uniform(size=(k, 2))
        flip = u.sum(axis=1) > 1
        u[flip] = 1 - u[flip]
        x = (verts[tri[:, 0]] + u[:, :1] * (verts[tri[:, 1]] - verts[tri[:, 0]])
             + u[:, 1:] * (verts[tri[:, 2]] - verts[tri[:, 0]]))
    return p + x @ rot.T


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_distance_never_over_estimates_the_sampled_one(tmp_path_factory, seed):
    rng = np.random.default_rng(seed)
    _, obst, hull = every_kind(rng, tmp_path_factory.mktemp("sampled"))
    a, b, r = near_segment(rng, np.zeros(3), 0.4)
    seg = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
    for o in (3, 4):
        rho = measure(obst, hull, o, a, b, r)[0]
        surf = surface_samples(rng, obst, hull, o)
        gaps = np.sqrt(((seg[:, None, :] - surf[None, :, :]) ** 2).sum(axis=2)).min()
        if rho > -r:  # apart: sampled pairs are never nearer than the exact distance
            assert rho <= gaps - r + 1e-12


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(1e-6, 0.05))
def test_distance_is_1_lipschitz_in_the_link_points(tmp_path_factory, seed, step):
    rng = np.random.default_rng(seed)
    _, obst, hull = every_kind(rng, tmp_path_factory.mktemp("lipschitz"))
    a, b, r = near_segment(rng, np.zeros(3), 0.3)
    da, db = rng.normal(size=(2, 3))
    da *= step * rng.uniform() / np.linalg.norm(da)
    db *= step / np.linalg.norm(db)
    for o in range(obst.shape[0]):
        for swept in (np.zeros(3), rng.normal(0.0, 0.2, 3)):
            ob = with_sweep(obst, o, swept)
            d0 = measure(ob, hull, o, a, b, r)[0]
            d1 = measure(ob, hull, o, a + da, b + db, r)[0]
            assert abs(d1 - d0) <= step + 1e-12


# -- broad phase ------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.5), st.floats(0.0, 0.3))
def test_broad_phase_is_the_references_lower_bound(seed, margin, reach):
    rng = np.random.default_rng(seed)
    m = 4
    centers, half = rng.uniform(-1.5, 1.5, (m, 3)), rng.uniform(0.05, 0.3, (m, 3))
    rots = np.stack([rotation(rng) for _ in range(m)])
    boxes = Boxes(centers, half, rots, exact_margin=margin)
    obst, hull = packed(boxes)
    a = rng.uniform(-0.8, 0.8, (4, 3))
    b = a + rng.normal(0.0, 0.25, (4, 3))
    r = rng.uniform(0.0, 0.08, 4)
    ref, _ = boxes.contacts(a, b, r, reach, 0)
    for i in range(4):
        for o in range(m):
            got = obstacle_rho(obst, hull, o, *a[i], *b[i], r[i], reach)
            exact = measure(obst, hull, o, a[i], b[i], r[i])[0]
            assert got <= exact + 1e-12
            assert got == pytest.approx(ref[i, o], abs=TOL)
            lower = lower_bound(obst, o, *a[i], *b[i], r[i])
            if lower >= max(reach, margin):
                assert got == lower  # skipped: the bound itself, no narrow phase
            else:
                assert got == exact


# -- the compiled Problem against the reference path -----------------------------------------


def boxes_near(robot, q, rng, m=4):
    """m rotated boxes within 15 cm of random link capsules at q, and > 7 cm from all."""
    st_ = robot.state(q)
    kept_c, kept_h, kept_r = [], [], []
    for _ in range(400):
        if len(kept_c) == m:
            break
        i = rng.integers(robot.n_links)
        p = st_.seg_a[i] + rng.uniform() * (st_.seg_b[i] - st_.seg_a[i])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        h, rot = rng.uniform(0.03, 0.12, 3), rotation(rng)
        c = p + (robot.radii[i] + np.linalg.norm(h) + rng.uniform(0.0, 0.08)) * u
        one = Boxes([c], [h], [rot], exact_margin=np.inf)
        if one.distances(st_.seg_a, st_.seg_b, robot.radii).min() > 0.07:
            kept_c.append(c)
            kept_h.append(h)
            kept_r.append(rot)
    return Boxes(np.array(kept_c), np.array(kept_h), np.array(kept_r))


@pytest.fixture(scope="module")
def convex_scenes(tmp_path_factory):
    """(robot, q0, obstacle groups) with boxes, a mesh hull and a floor near each arm."""
    from newtonapf.robots import load_robot

    rng = np.random.default_rng(21)
    out = {}
    d = tmp_path_factory.mktemp("scenes")
    for name, q0 in (("iiwa14", [0.3, 0.6, -0.2, -1.2, 0.4, 0.8, 0.1]),
                     ("panda", [0.2, -0.3, 0.1, -2.0, 0.1, 1.8, 0.6])):
        robot = load_robot(name)
        q0 = np.array(q0)
        st_ = robot.state(q0)
        boxes = boxes_near(robot, q0, rng)
        hull_file = write_hull(d / f"{name}.obj", rng.normal(size=(20, 3)) * 0.05)
        for _ in range(200):  # a hull 7-20 cm from the arm
            i = rng.integers(robot.n_links)
            u = rng.normal(size=3)
            p = st_.seg_b[i] + rng.uniform(0.15, 0.3) * u / np.linalg.norm(u)
            mesh = Meshes([hull_file], [p], [rotation(rng)], exact_margin=0.1)
            gap = mesh.distances(st_.seg_a, st_.seg_b, robot.radii).min()
            if 0.07 < gap < 0.2:
                break
        floor = HalfSpaces([[0.0, 0.0, 1.0]], [min(st_.seg_a[:, 2].min(), 0.0) - 0.3])
        out[name] = (robot, q0, [boxes, mesh, floor])
    return out


def convex_problem(robot, q0, groups):
    from newtonapf.fields import (
        Barrier,
        JointLimitRepulsion,
        ObstacleRepulsion,
        PositionAttraction,
        SelfCollisionRepulsion,
    )
    from newtonapf.geometry.proximity import World
    from newtonapf.problem import Problem

    fields = [ObstacleRepulsion(Barrier(0.03, 0.13, 2e-3, "paper_c1")),
              SelfCollisionRepulsion(Barrier(0.01, 0.05, 1e-3, "paper_c1")),
              JointLimitRepulsion(Barrier(0.0, 0.3, 1e-3, "paper_c1"), robot.lower, robot.upper)]
    goal = robot.state(q0).p_world_ee + np.array([0.2, 0.2, -0.1])
    return Problem(robot, World(robot, groups), PositionAttraction(goal), fields, 0.03, 0.01)


def compare_convex(fast, ref, q):
    """evaluate and model of both paths at q; coal's distances differ from ours by ~1e-13."""
    from conftest import assert_close

    ef, er = fast.evaluate(q), ref.evaluate(q)
    assert ef.clearance.safe == er.clearance.safe
    for a, b in ((ef.clearance.pairs, er.clearance.pairs),
                 (ef.clearance.links, er.clearance.links),
                 (ef.clearance.self_pairs, er.clearance.self_pairs)):
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL)
    assert ef.value == pytest.approx(er.value, rel=1e-8)
    if not er.clearance.safe:
        return 0
    mf, mr = fast.model(ef), ref.model(er)
    assert mf.value == pytest.approx(mr.value, rel=1e-8)
    assert_close(mf.g, mr.g, 1e-8, 1e-14, "g")
    assert_close(mf.hessian, mr.hessian, 1e-8, 1e-14, "H")
    assert mf.rows.shape == mr.rows.shape
    return mr.rows.shape[0]


@pytest.mark.parametrize("name", ["iiwa14", "panda"])
def test_box_and_mesh_problems_are_compiled_and_agree(name, convex_scenes, monkeypatch):
    from test_kernels_planar import twins

    robot, q0, groups = convex_scenes[name]
    fast, ref = twins(convex_problem(robot, q0, groups), monkeypatch)
    rng = np.random.default_rng(2)
    rows, tried = 0, 0
    for _ in range(30):
        q = q0 + rng.normal(0.0, 0.05, q0.shape)
        rows = max(rows, compare_convex(fast, ref, q))
        tried += ref.evaluate(q).clearance.safe
    assert tried >= 5 and rows > 3 * 3  # several obstacle terms were active
    # The box terms themselves: the compiled potential changes when the boxes go.
    bare = convex_problem(robot, q0, groups[1:])
    assert bare.evaluate(q0).value != pytest.approx(fast.evaluate(q0).value, rel=1e-6)


@pytest.mark.parametrize("name", ["iiwa14", "panda"])
def test_box_step_check_verdicts_and_runs_agree(name, convex_scenes, monkeypatch):
    from newtonapf.solver import SolverSettings, solve
    from newtonapf.solver.safety import step_is_safe
    from test_kernels_planar import twins

    robot, q0, groups = convex_scenes[name]
    fast, ref = twins(convex_problem(robot, q0, groups), monkeypatch)
    ef, er = fast.evaluate(q0), ref.evaluate(q0)
    rng = np.random.default_rng(4)
    seen = set()
    for scale in (0.01, 0.1, 0.4, 1.0):
        for _ in range(4):
            dq = rng.normal(0.0, scale, q0.shape)
            okf, _, nf = step_is_safe(fast, ef, dq)
            okr, _, nr = step_is_safe(ref, er, dq)
            assert (okf, nf) == (okr, nr)
            seen.add(okf)
    assert seen == {True, False}
    s = SolverSettings(step="safeguarded", max_iterations=15)
    rf, rr = solve(fast, q0, s), solve(ref, q0, s)
    assert (rf.iterations, rf.reason, rf.safety_cuts) == (rr.iterations, rr.reason,
                                                          rr.safety_cuts)
    # H is singular here (the arm is redundant: condition 1e48), and the damped step
    # amplifies the last-bit differences of g and H (1e-15 relative, checked at every
    # iterate below) to 1e-7 rad over 15 iterations.
    np.testing.assert_allclose(rf.q, rr.q, rtol=0, atol=1e-6)
    # At every iterate both paths' g and H agree to 1e-9 of their largest entry (within
    # 1e-12 alone; a whole-suite run once showed 4e-11, from coal's iterative distances
    # on the reference path).
    for q in rr.q:
        ef, er = fast.evaluate(q), ref.evaluate(q)
        mf, mr = fast.model(ef), ref.model(er)
        np.testing.assert_allclose(mf.g, mr.g, rtol=0, atol=1e-9 * np.abs(mr.g).max())
        np.testing.assert_allclose(mf.hessian, mr.hessian, rtol=0,
                                   atol=1e-9 * np.abs(mr.hessian).max())


def test_world_update_moves_boxes_and_meshes_in_the_kernel(convex_scenes, monkeypatch):
    from test_kernels_planar import twins

    robot, q0, groups = convex_scenes["iiwa14"]
    groups = [Boxes(groups[0].centers.copy(), groups[0].half_extents, groups[0].rotations),
              Meshes(groups[1].files, groups[1].positions.copy(), groups[1].rotations,
                     exact_margin=0.1), groups[2]]
    fast, ref = twins(convex_problem(robot, q0, groups), monkeypatch)
    before = fast.evaluate(q0)
    world = fast.world  # shared by both twins
    # (World.obstacle_positions() cannot be used: Meshes.positions, an array, hides the
    # ObstacleSet.positions() method.)
    moved = np.concatenate((groups[0].centers, groups[1].positions, [[np.nan] * 3]))
    moved[:-1] += [0.02, -0.03, 0.015]  # every box and the mesh; the floor stays (NaN)
    world.update(moved)
    after = fast.evaluate(q0)
    assert np.abs(after.clearance.pairs - before.clearance.pairs)[:, :-1].min() > 0.0
    compare_convex(fast, ref, q0)


def test_iiwa_pose_scene_plans_alike_on_both_paths(monkeypatch):
    """``plan scenes/iiwa_pose.toml`` (a wall, a cabinet box, a pipe; a pose goal)."""
    from importlib.resources import files

    from newtonapf.scene.load import load_scene
    from newtonapf.solver import solve
    from test_kernels_planar import twins

    sc = load_scene(files("newtonapf") / "scenes" / "iiwa_pose.toml")
    fast, ref = twins(sc.problem, monkeypatch)
    assert compare_convex(fast, ref, sc.q0) > 3 * 3  # the wall, cabinet and pipe act
    rf, rr = solve(fast, sc.q0, sc.settings), solve(ref, sc.q0, sc.settings)
    assert rf.reason == rr.reason == "goal"
    assert rf.iterations == rr.iterations
    np.testing.assert_allclose(rf.q, rr.q, rtol=0, atol=1e-6)
