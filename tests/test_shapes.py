"""Shapes for drawing agree with the objects' own data and distances."""

from __future__ import annotations

import numpy as np
import pytest

from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Sphere
from newtonapf.kinematics.planar import PlanarChain

coal_obstacles = pytest.importorskip("newtonapf.geometry.coal_obstacles")


def _dist_point_capsule(p, c: Capsule) -> float:
    ab = c.b - c.a
    t = np.clip((p - c.a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p - (c.a + t * ab)) - c.radius)


def test_sphere_shapes_give_the_distances_the_obstacles_compute():
    rng = np.random.default_rng(0)
    s = Spheres(rng.normal(size=(4, 3)), rng.uniform(0.1, 0.3, 4))
    shapes = s.shapes()
    assert all(isinstance(x, Sphere) for x in shapes)
    a, b = rng.normal(size=(3, 3)) * 2, rng.normal(size=(3, 3)) * 2
    r = np.array([0.05, 0.0, 0.1])
    rho = s.distances(a, b, r)
    for j, sh in enumerate(shapes):
        for i in range(3):
            link = Capsule(a[i], b[i], r[i])
            assert _dist_point_capsule(sh.center, link) - sh.radius == pytest.approx(rho[i, j])


def test_shapes_are_snapshots_that_do_not_follow_a_move():
    s = Spheres(np.zeros((1, 3)), 0.1)
    before = s.shapes()[0]
    s.set_positions(np.ones((1, 3)))
    assert np.allclose(before.center, 0.0)
    assert np.allclose(s.shapes()[0].center, 1.0)
    with pytest.raises(ValueError):
        before.center[0] = 5.0


def test_capsule_shapes_give_the_obstacle_distances():
    rng = np.random.default_rng(1)
    c = coal_obstacles.Capsules(rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), [0.1, 0.2, 0.0])
    pts = rng.normal(size=(20, 3)) * 2
    rho = c.distances(pts, pts, np.zeros(20))  # zero-length links: points
    for j, sh in enumerate(c.shapes()):
        for i, p in enumerate(pts):
            assert _dist_point_capsule(p, sh) == pytest.approx(rho[i, j], abs=1e-9)


def test_box_shapes_hold_exactly_the_points_the_box_has_inside():
    rng = np.random.default_rng(2)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = q * np.sign(np.linalg.det(q))
    boxes = coal_obstacles.Boxes([[0.2, -0.1, 0.4]], [[0.3, 0.1, 0.2]], rot, exact_margin=np.inf)
    (sh,) = boxes.shapes()
    assert isinstance(sh, Box)
    pts = sh.center + rng.uniform(-0.5, 0.5, size=(300, 3))
    local = (pts - sh.center) @ sh.rotation
    inside = np.all(np.abs(local) < sh.half_extents, axis=1)
    rho = boxes.distances(pts, pts, np.zeros(len(pts)))[:, 0]
    assert np.array_equal(rho[~inside] > 0, np.ones((~inside).sum(), bool))
    assert np.all(rho[inside] <= 1e-9)


def test_half_space_shape_plane_matches_the_signed_distance():
    h = coal_obstacles.HalfSpaces([[0.0, -2.0, 0.0]], points=[[0.0, 0.5, 0.0]])
    (sh,) = h.shapes()
    assert isinstance(sh, HalfSpace)
    p = np.array([[0.3, -1.0, 2.0]])
    assert h.distances(p, p, np.zeros(1))[0, 0] == pytest.approx(sh.normal @ p[0] - sh.offset)
    assert sh.normal @ sh.point == pytest.approx(sh.offset)


def test_link_shapes_are_the_robot_capsules_at_a_configuration():
    chain = PlanarChain(np.array([0.5, 0.4, 0.3]), link_radius=np.array([0.05, 0.04, 0.03]))
    q = np.array([0.3, -0.7, 1.1])
    links = chain.link_shapes(chain.state(q))
    angles = np.cumsum(q)
    tip = np.array([0.0, 0.0])
    for c, length, angle, r in zip(links, [0.5, 0.4, 0.3], angles, [0.05, 0.04, 0.03],
                                   strict=True):
        assert np.allclose(c.a, tip)
        tip = tip + length * np.array([np.cos(angle), np.sin(angle)])
        assert np.allclose(c.b, tip)
        assert c.radius == pytest.approx(r)


def test_a_urdf_robot_keeps_its_urdf_path():
    from newtonapf.robots import load_robot, urdf_path

    robot = load_robot("panda")
    assert robot.urdf_path is not None
    assert robot.urdf_path.endswith("panda.urdf")
    assert open(robot.urdf_path).read() == open(urdf_path("panda")).read()
