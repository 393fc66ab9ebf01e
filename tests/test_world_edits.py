"""Run-time edits of the world: add, remove, resize and rotate obstacles between solves.

After each edit, both kernel paths measure the new world: every link/obstacle distance
equals a brute-force one (dense samples along each link's axis against the obstacle's
own closed form), and the compiled evaluation equals a problem built from scratch
around the edited obstacles.
"""

from __future__ import annotations

import numpy as np
import pytest

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.scene import scene_from_dict

pytest.importorskip("pinocchio")
coal_obstacles = pytest.importorskip("newtonapf.geometry.coal_obstacles")
Boxes, Capsules = coal_obstacles.Boxes, coal_obstacles.Capsules
from newtonapf.geometry.obstacles import Spheres  # noqa: E402

S = np.linspace(0.0, 1.0, 4001)


OBSTACLES = [
    {"type": "sphere", "name": "ball", "center": [0.45, 0.25, 0.6], "radius": 0.05},
    {"type": "sphere", "center": [-0.5, 0.0, 0.5], "radius": 0.05},
    {"type": "box", "name": "crate", "center": [0.5, -0.35, 0.5], "size": [0.1, 0.2, 0.3]},
    {"type": "capsule", "name": "bar", "a": [0.0, 0.45, 0.2], "b": [0.0, 0.45, 0.8],
     "radius": 0.03},
]


def _scene(obstacles=None):
    return scene_from_dict({
        "robot": {"type": "urdf", "model": "iiwa14", "q0": "home"},
        "goal": {"position": [0.4, 0.3, 0.5]},
        "obstacles": OBSTACLES if obstacles is None else obstacles})


@pytest.fixture(params=["numba", "numpy"])
def backend(request, monkeypatch):
    monkeypatch.setenv("NEWTONAPF_KERNELS", request.param)
    return request.param


def _brute(problem, q):
    """(L, M) link/obstacle surface distances by dense sampling of each link's axis [m]."""
    st = problem.robot.state(q)
    radii = problem.robot.radii
    cols = []
    for g in problem.world.obstacles:
        for k in range(g.count):
            d = []
            for i in range(st.seg_a.shape[0]):
                pts = st.seg_a[i] + S[:, None] * (st.seg_b[i] - st.seg_a[i])
                if type(g) is Spheres:
                    r = np.linalg.norm(pts - g.centers[k], axis=1) - g.radii[k]
                elif type(g) is Capsules:
                    a, b = g.starts[k], g.ends[k]
                    t = np.clip((pts - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
                    r = np.linalg.norm(pts - (a + t[:, None] * (b - a)), axis=1) - g.radii[k]
                else:  # a box: the point's distance to it, in its own frame
                    local = (pts - g.centers[k]) @ g.rotations[k]
                    out = np.maximum(np.abs(local) - g.half_extents[k], 0.0)
                    r = np.linalg.norm(out, axis=1)
                d.append(r.min() - radii[i])
            cols.append(d)
    return np.array(cols).T


def _check(scene, fresh_obstacles, tol=2e-4):
    """Distances against brute force, and the evaluation against a fresh problem."""
    problem = scene.problem
    q = scene.q0
    ev = problem.evaluate(q)
    rho = ev.clearance.pairs + problem.rho0
    brute = _brute(problem, q)
    near = brute < 0.15  # far pairs may carry a broad-phase lower bound
    assert rho.shape == brute.shape
    np.testing.assert_allclose(rho[near], brute[near], atol=tol)
    assert np.all(rho[~near] <= brute[~near] + tol)
    fresh = _scene(fresh_obstacles).problem
    ev2 = fresh.evaluate(q)
    np.testing.assert_allclose(ev.value, ev2.value, rtol=1e-12)
    np.testing.assert_allclose(problem.model(ev).g, fresh.model(ev2).g, rtol=1e-10,
                               atol=1e-14)


def _obstacles(scene):
    return [dict(o) for o in OBSTACLES]


def test_add_and_remove(backend):
    scene = _scene()
    world = scene.problem.world
    obs = _obstacles(scene)
    world.add(Spheres(np.array([[0.3, -0.2, 0.9]]), 0.04), names=["new"])
    assert world.n_obstacles == 5 and world.names[-1] == "new"
    _check(scene, [*obs, {"type": "sphere", "center": [0.3, -0.2, 0.9], "radius": 0.04}])
    world.remove("ball")  # one of a group of two spheres
    assert world.names == [None, "crate", "bar", "new"]
    _check(scene, [obs[1], obs[2], obs[3],
                   {"type": "sphere", "center": [0.3, -0.2, 0.9], "radius": 0.04}])
    world.remove(1)  # the box, alone in its group
    _check(scene, [obs[1], obs[3],
                   {"type": "sphere", "center": [0.3, -0.2, 0.9], "radius": 0.04}])
    with pytest.raises(UnknownNameError, match="World.remove: .*valid choices: bar, new"):
        world.remove("crate")
    with pytest.raises(InputError, match="World.add: the group is 2-D"):
        world.add(Spheres(np.zeros((1, 2)), 0.1))


def test_resize_and_rotate(backend):
    scene = _scene()
    world = scene.problem.world
    obs = _obstacles(scene)
    world.set_radius("ball", 0.08)
    obs[0]["radius"] = 0.08
    _check(scene, obs)
    world.set_size("crate", [0.2, 0.3, 0.1])
    obs[2]["size"] = [0.2, 0.3, 0.1]
    _check(scene, obs)
    c, s = np.cos(0.7), np.sin(0.7)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    world.set_rotation("crate", rz)
    obs[2]["orientation"] = [np.cos(0.35), 0.0, 0.0, np.sin(0.35)]
    _check(scene, obs)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    world.set_rotation("bar", rx)  # the axis becomes rx's z, about the midpoint
    half = 0.3 * rx[:, 2]
    mid = np.array([0.0, 0.45, 0.5])
    obs[3]["a"], obs[3]["b"] = list(mid - half), list(mid + half)
    _check(scene, obs)
    world.set_radius("bar", 0.06)
    obs[3]["radius"] = 0.06
    _check(scene, obs)


def test_bad_edits_are_refused_in_one_line():
    world = _scene().problem.world
    for call, text in (
        (lambda: world.set_radius("crate", 0.1), "World.set_radius: a Boxes obstacle has no"),
        (lambda: world.set_radius("ball", -0.1), "World.set_radius: must be finite and >= 0"),
        (lambda: world.set_size("ball", [1, 1, 1]), "World.set_size: a Spheres obstacle"),
        (lambda: world.set_size("crate", [1, 0, 1]), "World.set_size: must be 3 finite"),
        (lambda: world.set_rotation("ball", np.eye(3)), "World.set_rotation: a Spheres"),
        (lambda: world.set_rotation("crate", 2 * np.eye(3)), "must be a (3, 3) rotation"),
        (lambda: world.set_radius(9, 0.1), "World.set_radius: must be an index in [0, 3]"),
        (lambda: world.add(Spheres(np.ones((1, 3)), 0.1), names=["ball"]),
         "World.names[4].name: 'ball' is already the name of World.names[0]"),
    ):
        with pytest.raises(InputError) as info:
            call()
        assert text in str(info.value), str(info.value)


def test_a_controller_keeps_ticking_after_an_add_and_a_remove():
    # The fused tick's arrays are sized by the number of obstacles: it resizes them.
    from newtonapf.control import Controller

    scene = _scene()
    ctl = Controller(scene.problem, rate=100.0)
    q = scene.q0.copy()
    for k in range(6):
        if k == 2:
            scene.problem.world.add(Spheres(np.array([[0.3, -0.2, 0.9]]), 0.04))
        if k == 4:
            scene.problem.world.remove("ball")
        ctl.step(q)
        q = ctl.command.q.copy()
        m = scene.problem.world.n_obstacles
        assert ctl.last.evaluation.clearance.pairs.shape[1] == m
        assert np.isfinite(ctl.last.clearance)
        if ctl.fused is not None:
            assert ctl.fused.forecast.shape[0] == m
        assert np.all(np.isfinite(q))
