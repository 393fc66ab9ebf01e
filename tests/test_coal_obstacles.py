"""3-D distances: our closed forms against coal, coal-backed sets against brute force, the
contact conventions, the broad phase, and bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import newtonapf.geometry.coal_obstacles as co
from newtonapf.errors import InputError
from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces, Meshes
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.chain import spatial_chain

coal = co.coal


def random_links(rng, n=6):
    a = rng.uniform(-0.8, 0.8, (n, 3))
    b = a + rng.normal(0.0, 0.25, (n, 3))
    return a, b, rng.uniform(0.0, 0.08, n)


def coal_capsule(a, b, r):
    """A coal capsule on segment [a, b] (built here, independently of the module)."""
    ab = b - a
    length = float(np.linalg.norm(ab))
    z = ab / length if length > 0 else np.array([0.0, 0.0, 1.0])
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).toRotationMatrix()
    return coal.Capsule(float(r), length), coal.Transform3s(rot, 0.5 * (a + b))


def coal_distance(s1, t1, s2, t2):
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.gjk_tolerance = 1e-10
    d = coal.distance(s1, t1, s2, t2, req, res)
    return d, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())


def check_conventions(c, seg_a, seg_b, radii, other_radius=None):
    """point on the link axis, normal = unit(point - other), rho = |point - other| - radii."""
    ab = seg_b[c.link] - seg_a[c.link]
    rel = c.point - seg_a[c.link]
    t = np.einsum("md,md->m", rel, ab) / np.maximum(np.einsum("md,md->m", ab, ab), 1e-300)
    assert np.all((t > -1e-9) & (t < 1 + 1e-9))
    np.testing.assert_allclose(rel, t[:, None] * ab, atol=1e-8)
    diff = c.point - c.other_point
    s = np.linalg.norm(diff, axis=1)
    extra = 0.0 if other_radius is None else other_radius[c.obstacle]
    np.testing.assert_allclose(c.rho, s - radii[c.link] - extra, atol=1e-8)
    np.testing.assert_allclose(c.normal, diff / s[:, None], atol=1e-7)
    assert np.all((c.kappa == 0) | np.isclose(c.kappa, 1 / s))


# -- our closed forms against coal -----------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
def test_spheres_in_3d_match_coal(seed):
    rng = np.random.default_rng(seed)
    a, b, r = random_links(rng)
    centers, sr = rng.uniform(-0.8, 0.8, (5, 3)), rng.uniform(0.0, 0.1, 5)
    spheres = Spheres(centers, sr)
    rho, c = spheres.contacts(a, b, r, np.inf, 0)
    assert len(c) == a.shape[0] * 5
    check_conventions(c, a, b, r, other_radius=sr)
    for k in range(len(c)):
        li, oi = c.link[k], c.obstacle[k]
        d, p1, _ = coal_distance(
            *coal_capsule(a[li], b[li], r[li]),
            coal.Sphere(max(sr[oi], 1e-9)),
            coal.Transform3s(np.eye(3), centers[oi]),
        )
        assert abs(rho[li, oi] - d) < 1e-8
        if d > 0:  # the nearest capsule point lies on the normal from the axis point
            np.testing.assert_allclose(p1, c.point[k] - r[li] * c.normal[k], atol=1e-7)
    np.testing.assert_allclose(spheres.distances(a, b, r), rho, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_self_distances_match_coal(seed):
    chain = spatial_chain(8, link_length=0.15, link_radius=0.03)
    rng = np.random.default_rng(seed)
    state = chain.state(rng.uniform(-2.5, 2.5, 8))
    world = World(chain, [])
    prox = world.proximity(state, 0.0, np.inf)
    for k, (i, j) in enumerate(chain.self_pairs):
        d, _, _ = coal_distance(
            *coal_capsule(state.seg_a[i], state.seg_b[i], chain.radii[i]),
            *coal_capsule(state.seg_a[j], state.seg_b[j], chain.radii[j]),
        )
        assert abs(prox.self_rho[k] - d) < 1e-8


@pytest.mark.parametrize("seed", range(3))
def test_capsule_obstacles_match_coal(seed):
    rng = np.random.default_rng(seed)
    a, b, r = random_links(rng)
    oa, ob, orad = random_links(rng, 4)
    caps = Capsules(oa, ob, orad)
    rho, c = caps.contacts(a, b, r, np.inf, 3)
    check_conventions(c, a, b, r, other_radius=np.r_[np.zeros(3), orad])
    assert set(c.obstacle) == {3, 4, 5, 6}
    for li in range(a.shape[0]):
        for oi in range(4):
            d, _, _ = coal_distance(
                *coal_capsule(a[li], b[li], r[li]), *coal_capsule(oa[oi], ob[oi], orad[oi])
            )
            assert abs(rho[li, oi] - d) < 1e-8
    np.testing.assert_allclose(caps.distances(a, b, r), rho, atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_halfspaces_match_coal(seed):
    rng = np.random.default_rng(seed)
    a, b, r = random_links(rng)
    n = rng.normal(size=(3, 3))
    d = rng.normal(0.0, 0.3, 3)
    hs = HalfSpaces(n, d)
    rho, c = hs.contacts(a, b, r, np.inf, 0)
    for k in range(len(c)):
        li, oi = c.link[k], c.obstacle[k]
        dc, p1, _ = coal_distance(
            *coal_capsule(a[li], b[li], r[li]),
            coal.Halfspace(hs.normals[oi], hs.offsets[oi]),
            coal.Transform3s(),
        )
        assert abs(rho[li, oi] - dc) < 1e-9
        np.testing.assert_allclose(c.point[k] - r[li] * c.normal[k], p1, atol=1e-8)
    assert np.all(c.kappa == 0)
    np.testing.assert_allclose(c.normal, hs.normals[c.obstacle], atol=1e-15)
    # The witness lies on the plane, straight below the control point.
    on = np.einsum("md,md->m", c.other_point, hs.normals[c.obstacle]) - hs.offsets[c.obstacle]
    np.testing.assert_allclose(on, 0.0, atol=1e-12)
    above = c.rho > -r[c.link]
    check_conventions(c.take(above), a, b, r)


def test_halfspace_from_a_point_and_bad_input():
    hs = HalfSpaces([[0.0, 0.0, 2.0]], points=[[5.0, 1.0, 0.7]])
    np.testing.assert_allclose(hs.offsets, [0.7])
    np.testing.assert_allclose(hs.normals, [[0.0, 0.0, 1.0]])
    with pytest.raises(InputError, match="obstacles.normal"):
        HalfSpaces([[0.0, 0.0, 0.0]], [0.0])
    with pytest.raises(InputError, match="obstacles.offset"):
        HalfSpaces([[0.0, 0.0, 1.0]])


# -- coal-backed sets against brute force --------------------------------------------------


def brute_box(a, b, r, center, half, rot, k=4001):
    """Sampled segment points' exact distances to a box (a one-sided discretisation)."""
    p = a + np.linspace(0.0, 1.0, k)[:, None] * (b - a)
    local = (p - center) @ rot
    q = np.clip(local, -half, half)
    d = np.linalg.norm(local - q, axis=1)
    disc = np.linalg.norm(b - a) / (2 * (k - 1))
    return float(d.min()) - r, disc, q[np.argmin(d)] @ rot.T + center


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_box_distance_agrees_with_brute_force(seed):
    rng = np.random.default_rng(seed)
    a, b, r = random_links(rng, 3)
    half = rng.uniform(0.05, 0.3, (2, 3))
    rot = np.stack([pin.exp3(rng.normal(size=3)) for _ in range(2)])
    centers = rng.uniform(-0.8, 0.8, (2, 3))
    boxes = Boxes(centers, half, rot, exact_margin=np.inf)
    rho, c = boxes.contacts(a, b, r, np.inf, 0)
    for k in range(len(c)):
        li, oi = c.link[k], c.obstacle[k]
        ref, disc, _ = brute_box(a[li], b[li], r[li], centers[oi], half[oi], rot[oi])
        if ref + r[li] > 1e-6:  # separated axis (inside, the sampled value is 0)
            assert ref - disc - 1e-9 <= c.rho[k] <= ref + 1e-9
            # The witness is on the box surface.
            w = (c.other_point[k] - centers[oi]) @ rot[oi]
            assert np.all(np.abs(w) <= half[oi] + 1e-8)
            assert np.any(np.abs(np.abs(w) - half[oi]) < 1e-8)
    sep = c.rho + r[c.link] > 1e-6
    check_conventions(c.take(sep), a, b, r)


def test_box_face_edge_and_vertex_curvature():
    box = Boxes([[0.0, 0.0, 0.0]], [[0.5, 0.5, 0.5]], exact_margin=np.inf)
    r = np.array([0.05, 0.05, 0.05])
    # Above the top face, beyond an edge, beyond a corner.
    a = np.array([[-0.1, 0.0, 0.8], [0.8, 0.0, 0.9], [0.8, 0.9, 1.0]])
    b = a + np.array([0.2, 0.0, 0.0])
    b[1] = a[1] + [0.0, 0.1, 0.0]
    b[2] = a[2] + [0.1, 0.1, 0.1]
    rho, c = box.contacts(a, b, r, np.inf, 0)
    order = np.argsort(c.link)
    kappa, s = c.kappa[order], np.linalg.norm(c.point - c.other_point, axis=1)[order]
    assert kappa[0] == 0.0
    np.testing.assert_allclose(c.normal[order][0], [0.0, 0.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(kappa[1:], 1.0 / s[1:], rtol=1e-12)
    np.testing.assert_allclose(
        rho[:, 0],
        [0.3 - 0.05, np.hypot(0.3, 0.4) - 0.05, np.sqrt(0.3**2 + 0.4**2 + 0.5**2) - 0.05],
        atol=1e-8,
    )


@pytest.mark.parametrize("seed", range(2))
def test_boxes_match_coal_box_box_free_reference(seed):
    """Boxes against coal's distance between the capsule and a coal.Box built here."""
    rng = np.random.default_rng(seed)
    a, b, r = random_links(rng)
    half = rng.uniform(0.05, 0.3, (3, 3))
    rot = np.stack([pin.exp3(rng.normal(size=3)) for _ in range(3)])
    centers = rng.uniform(-0.8, 0.8, (3, 3))
    rho = Boxes(centers, half, rot, exact_margin=np.inf).distances(a, b, r)
    for li in range(a.shape[0]):
        for oi in range(3):
            d, _, _ = coal_distance(
                *coal_capsule(a[li], b[li], r[li]),
                coal.Box(*(2 * half[oi])),
                coal.Transform3s(rot[oi], centers[oi]),
            )
            assert abs(rho[li, oi] - d) < 1e-8


def write_cube(path, scale=1.0):
    v = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    faces = ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"]
    path.write_text(
        "".join(f"v {scale * x} {scale * y} {scale * z}\n" for x, y, z in v)
        + "".join(f"f {f}\n" for f in faces)
    )
    return path


def test_mesh_of_a_cube_is_that_box(tmp_path):
    cube = write_cube(tmp_path / "cube.obj")
    rng = np.random.default_rng(4)
    a, b, r = random_links(rng)
    rot = pin.exp3(np.array([0.3, -0.2, 0.5]))
    mesh = Meshes([cube], [[0.1, 0.2, 0.0]], [rot], scale=[0.4, 0.6, 0.2], exact_margin=np.inf)
    box = Boxes([[0.1, 0.2, 0.0]], [[0.2, 0.3, 0.1]], [rot], exact_margin=np.inf)
    r1, c1 = mesh.contacts(a, b, r, np.inf, 0)
    r2, c2 = box.contacts(a, b, r, np.inf, 0)
    np.testing.assert_allclose(r1, r2, atol=1e-8)
    np.testing.assert_allclose(c1.other_point, c2.other_point, atol=1e-6)
    np.testing.assert_array_equal(c1.kappa == 0, c2.kappa == 0)


def test_mesh_distance_is_to_its_convex_hull(tmp_path):
    """An L-shaped (non-convex) mesh: the measured distance never exceeds the true one."""
    # Two unit cubes side by side along x make a box; drop the top half of the second.
    path = tmp_path / "step.obj"
    v = [
        (0, 0, 0),
        (2, 0, 0),
        (2, 1, 0),
        (0, 1, 0),
        (0, 0, 1),
        (1, 0, 1),
        (1, 1, 1),
        (0, 1, 1),
        (1, 0, 0.5),
        (2, 0, 0.5),
        (2, 1, 0.5),
        (1, 1, 0.5),
    ]
    f = [
        "1 2 3 4",
        "5 6 7 8",
        "1 2 10 9 6 5",
        "4 3 11 12 7 8",
        "1 4 8 5",
        "2 3 11 10",
        "9 10 11 12",
        "6 9 12 7",
    ]
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v) + "".join(f"f {x}\n" for x in f))
    mesh = Meshes([path], exact_margin=np.inf)
    # A point above the low step: true distance 0.5 to the step, hull is nearer.
    a = np.array([[1.5, 0.5, 1.0]])
    d = mesh.distances(a, a, np.zeros(1))[0, 0]
    assert 0.0 < d < 0.5


def test_missing_or_unreadable_mesh_names_the_field(tmp_path):
    with pytest.raises(InputError) as err:
        Meshes([tmp_path / "nope.stl"], field="obstacles[2].file")
    assert err.value.field == "obstacles[2].file" and "nope.stl" in str(err.value)
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing here\n")
    with pytest.raises(InputError) as err:
        Meshes([bad], field="obstacles[0].file")
    assert err.value.field == "obstacles[0].file" and "\n" not in str(err.value)


def test_bad_boxes_and_capsules():
    with pytest.raises(InputError, match="obstacles.half_extents"):
        Boxes([[0.0, 0.0, 0.0]], [[0.1, 0.0, 0.1]])
    with pytest.raises(InputError, match="obstacles.rotation"):
        Boxes([[0.0, 0.0, 0.0]], [[0.1, 0.1, 0.1]], np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="obstacles.radius"):
        Capsules([[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [-0.1])
    with pytest.raises(InputError, match="obstacles.center"):
        Boxes([[0.0, np.nan, 0.0]], [[0.1, 0.1, 0.1]])


# -- broad phase -----------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.5))
def test_distances_never_over_estimate(seed, margin):
    rng = np.random.default_rng(seed)
    a, b, r = random_links(rng, 4)
    half = rng.uniform(0.05, 0.3, (4, 3))
    rot = np.stack([pin.exp3(rng.normal(size=3)) for _ in range(4)])
    centers = rng.uniform(-1.5, 1.5, (4, 3))
    exact = Boxes(centers, half, rot, exact_margin=np.inf).distances(a, b, r)
    cheap = Boxes(centers, half, rot, exact_margin=margin)
    got = cheap.distances(a, b, r)
    assert np.all(got <= exact + 1e-9)
    near = got < margin
    np.testing.assert_allclose(got[near], exact[near], atol=1e-9)
    rho, c = cheap.contacts(a, b, r, 0.1, 0)
    assert np.all(rho <= exact + 1e-9)
    np.testing.assert_allclose(np.sort(c.rho), np.sort(exact[exact < 0.1]), atol=1e-9)


def test_far_pairs_cost_no_coal_call(monkeypatch):
    calls = []
    real = co.coal.distance

    def counting(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(co.coal, "distance", counting)
    a = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 5.0]])
    b = a + [0.0, 0.0, 0.3]
    r = np.array([0.05, 0.05])
    boxes = Boxes([[3.0, 0.0, 0.0], [0.0, 0.0, 5.7]], [[0.1, 0.1, 0.1]] * 2, exact_margin=0.2)
    rho, c = boxes.contacts(a, b, r, 0.1, 0)
    assert len(calls) == 1  # only link 2 / box 2, whose bounding spheres are close
    assert len(c) == 0
    assert rho[0, 0] > 2.5 and rho[0, 0] < 3.0 - 0.1 - 0.05
