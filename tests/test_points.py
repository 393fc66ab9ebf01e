"""Point clouds (``type = "points"``): the compiled grid against brute force, both kernel
paths against each other, the repulsion's derivatives, World.update_points seen by the
controller, and the refused inputs."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("coal")

from conftest import assert_close  # noqa: E402
from newtonapf.errors import InputError, UnknownNameError  # noqa: E402
from newtonapf.fields import (  # noqa: E402
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    PositionAttraction,
)
from newtonapf.geometry.obstacles import Spheres  # noqa: E402
from newtonapf.geometry.points import Points  # noqa: E402
from newtonapf.geometry.proximity import World  # noqa: E402
from newtonapf.kernels.obstacle_pack import ObstaclePacker  # noqa: E402
from newtonapf.kernels.obstacles import obstacle_distance, obstacle_rho  # noqa: E402
from newtonapf.problem import Problem  # noqa: E402
from newtonapf.robots import load_robot  # noqa: E402
from newtonapf.scene import scene_from_dict  # noqa: E402
from newtonapf.solver import SolverSettings, solve  # noqa: E402
from test_kernels_spatial import compare, twins  # noqa: E402

Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
REACH = 0.13


def brute(points, radius, a, b, r):
    """Surface distance of capsule ``[a, b]`` (radius r) to the cloud, by the sphere set."""
    return float(Spheres(points, np.full(len(points), radius)).distances(
        a[None], b[None], np.array([r])).min())


def clouds(rng):
    """Clouds that stress the grid: random, on cell boundaries, flat, sparse, tiny."""
    h = REACH
    lattice = h * np.stack(np.meshgrid(*[np.arange(-3, 4)] * 3), -1).reshape(-1, 3)
    yield "box", rng.uniform(-0.4, 0.4, (3000, 3))
    # Points exactly on the cell faces, and a hair either side of them.
    yield "on cell faces", np.concatenate((lattice, lattice + 1e-9, lattice - 1e-9))
    wall = np.column_stack((rng.uniform(-0.5, 0.5, 2000), np.full(2000, 0.1),
                            rng.uniform(-0.5, 0.5, 2000)))
    yield "wall", wall
    # Far apart: the grid is capped and its cells grow.
    yield "sparse", rng.uniform(-5.0, 5.0, (400, 3))
    yield "one point", np.array([[0.05, -0.02, 0.03]])


def test_grid_distance_is_brute_force_at_random_segments():
    rng = np.random.default_rng(11)
    radius = 0.01
    for name, pts in clouds(rng):
        group = Points(pts, radius)
        packer = ObstaclePacker([group], cell=REACH)
        obst, hull = packer.rows([group]), packer.hull
        assert obst[0, 9] * obst[0, 10] * obst[0, 8] > 1 or name == "one point", name
        for k in range(300):
            a = rng.uniform(-0.6, 0.6, 3) if k % 3 else pts[rng.integers(len(pts))] + \
                rng.normal(0.0, 0.08, 3)
            b = a + rng.normal(0.0, 0.25, 3)
            r = rng.uniform(0.0, 0.06)
            exact = brute(pts, radius, a, b, r)
            rho, *rest = obstacle_distance(obst, hull, 0, *a, *b, r)
            assert rho == pytest.approx(exact, abs=1e-12), (name, k)
            w = np.array(rest[7:10])
            # The witness is a point of the cloud, the nearest one.
            assert np.min(np.linalg.norm(pts - w, axis=1)) < 1e-15, (name, k)
            fast = obstacle_rho(obst, hull, 0, *a, *b, r, REACH)
            if exact < REACH:
                assert fast == pytest.approx(exact, abs=1e-12), (name, k)
            else:  # beyond the reach: a lower bound, itself at or beyond the reach
                assert REACH <= fast <= exact + 1e-12, (name, k)


def test_an_empty_cloud_is_no_obstacle():
    group = Points(np.zeros((0, 3)), 0.01)
    packer = ObstaclePacker([group], cell=REACH)
    obst, hull = packer.rows([group]), packer.hull
    a, b = np.zeros(3), np.ones(3)
    assert obstacle_rho(obst, hull, 0, *a, *b, 0.05, REACH) == np.inf
    assert obstacle_distance(obst, hull, 0, *a, *b, 0.05)[0] == np.inf
    assert np.all(group.distances(a[None], b[None], np.array([0.05])) == np.inf)


def _problem(points, radius=0.01, goal_shift=(0.15, 0.15, -0.1)):
    robot = load_robot("panda")
    world = World(robot, [Points(points, radius)])
    goal = robot.state(Q0).p_world_ee + np.array(goal_shift)
    fields = [ObstacleRepulsion(Barrier(0.03, REACH, 2e-3, "paper_c2")),
              JointLimitRepulsion(Barrier(0.0, 0.15, 1e-3), robot.lower, robot.upper)]
    return Problem(robot, world, PositionAttraction(goal), fields, 0.03, 0.01)


def _nearest_points(pts, st, radii):
    """(L,) each link's nearest point of the cloud (brute force, by the sphere set)."""
    return np.argmin(Spheres(pts, np.full(len(pts), 0.01)).distances(st.seg_a, st.seg_b,
                                                                      radii), axis=1)


def _cloud_near_hand(rng, n=1500, gap=0.06, single=True):
    """A cube of points (3 cm half side) about ``gap`` (surface) from one link at Q0 (with
    ``single``, every link within the reach nearest the same point): drawn until so."""
    robot = load_robot("panda")
    st = robot.state(Q0)
    radii = robot.radii
    for _ in range(1000):
        i = int(rng.integers(len(radii) // 2, len(radii)))  # a link the joints move
        c = st.seg_a[i] + rng.uniform() * (st.seg_b[i] - st.seg_a[i])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        pts = c + u * (radii[i] + gap + 0.06) + 0.03 * rng.uniform(-1.0, 1.0, (n, 3))
        rho = Points(pts, 0.01).distances(st.seg_a, st.seg_b, radii)[:, 0]
        near = rho < REACH
        alone = not single or (near[i] and len(set(_nearest_points(pts, st, radii)[near]))
                               == 1)
        if alone and rho.min() > 0.035 and pts[:, 2].min() > 0.05:
            return pts
    raise RuntimeError("no placement")  # pragma: no cover


def _repulsion(p, free, q, hessian=False):
    """The cloud's own part of (u, g[, H]) at q: the problem less the one without it."""
    ev, ef = p.evaluate(q), free.evaluate(q)
    mp, mf = p.model(ev), free.model(ef)
    out = (ev.value - ef.value, mp.g - mf.g)
    return (*out, mp.hessian - mf.hessian) if hessian else out


def test_gradient_is_the_finite_difference_of_the_potential():
    rng = np.random.default_rng(3)
    pts = _cloud_near_hand(rng)
    p, free = _problem(pts), _problem(np.zeros((0, 3)))
    assert p._kernel is not None
    for _ in range(4):
        q = Q0 + rng.normal(0.0, 0.02, 7)
        ev = p.evaluate(q)
        assert ev.clearance.safe
        assert ev.clearance.pairs.min() + p.rho0 < REACH  # the cloud's field is on
        u, g = _repulsion(p, free, q)
        assert u > 0.0 and np.linalg.norm(g) > 0.0
        fd = np.zeros(7)
        for k in range(7):
            e = np.zeros(7)
            e[k] = 1e-6
            fd[k] = (_repulsion(p, free, q + e)[0] - _repulsion(p, free, q - e)[0]) / 2e-6
        assert_close(g, fd, 1e-5, 0.0, "g of the cloud's repulsion")


def test_the_cloud_acts_as_the_sphere_at_its_nearest_point():
    # g and H (hess u = that of a sphere: its normal and curvature 1/|p - c|) of the
    # cloud equal those of one sphere at the point nearest the links within reach.
    rng = np.random.default_rng(4)
    pts = _cloud_near_hand(rng)
    p, free = _problem(pts), _problem(np.zeros((0, 3)))
    st = p.robot.state(Q0)
    rho = Points(pts, 0.01).distances(st.seg_a, st.seg_b, p.robot.radii)[:, 0]
    near = rho < REACH
    (k,) = set(_nearest_points(pts, st, p.robot.radii)[near])
    sphere = Problem(p.robot, World(p.robot, [Spheres(pts[k:k + 1], np.array([0.01]))]),
                     p.attraction, p.fields[1:], 0.03, 0.01)
    uc, gc, hc = _repulsion(p, free, Q0, hessian=True)
    us, gs, hs = _repulsion(sphere, free, Q0, hessian=True)
    assert uc > 0.0 and uc == pytest.approx(us, rel=1e-10)
    assert_close(gc, gs, 1e-9, 0.0, "g")
    assert_close(hc, hs, 1e-9, 0.0, "H")


def test_both_paths_agree_along_a_plan(monkeypatch):
    rng = np.random.default_rng(5)
    pts = _cloud_near_hand(rng, n=4000, gap=0.04, single=False)
    fast, ref = twins(_problem(pts), monkeypatch)
    compare(fast, ref, Q0)
    s = SolverSettings(max_iterations=25)
    rf, rr = solve(fast, Q0, s, check_goal=False), solve(ref, Q0, s, check_goal=False)
    assert (rf.iterations, rf.reason, rf.safety_cuts) == (rr.iterations, rr.reason,
                                                          rr.safety_cuts)
    # Every iterate's distances, g and H agree to the kernels' bars; the runs themselves
    # to 1e-6 only: where two points of a dense cloud are within rounding of equally
    # near, either may be the nearest, and the runs part by its neighbour's gradient.
    for q in rr.q[::5]:
        compare(fast, ref, q)
    assert_close(rf.q, rr.q, 1e-6, 1e-12, "iterates")
    # The cloud shaped the run: without it the iterates differ.
    free = solve(_problem(np.zeros((0, 3))), Q0, s, check_goal=False)
    assert np.abs(free.q[-1] - rf.q[-1]).max() > 1e-3


@pytest.fixture(params=["numba", "numpy"])
def backend(request, monkeypatch):
    monkeypatch.setenv("NEWTONAPF_KERNELS", request.param)
    return request.param


def _run(ctl, q, ticks, cloud, at=None):
    """Tick; returns the last q, the smallest cloud clearance and the last report."""
    low = np.inf
    for k in range(ticks):
        if at is not None and k in at:
            at[k]()
        ctl.step(q)
        q = ctl.command.q.copy()
        low = min(low, float(ctl.last.evaluation.clearance.pairs[:, cloud].min()))
    return q, low, ctl.last


def test_update_points_is_seen_by_the_controller(backend):
    from newtonapf.control import Controller

    scene = scene_from_dict({
        "robot": {"type": "urdf", "model": "panda", "q0": Q0.tolist()},
        "goal": {"position": [0.5, -0.2, 0.3]},
        "obstacles": [{"type": "points", "name": "camera", "points": [], "radius": 0.005}]})
    p = scene.problem
    assert (p._kernel is not None) == (backend == "numba")
    world = p.world
    goal = p.robot.state(Q0).p_world_ee + np.array([0.15, 0.15, -0.1])
    p.set_goal(goal)
    ctl = Controller(p, rate=100.0)
    assert (ctl.fused is not None) == (backend == "numba")
    # With the cloud empty the arm reaches the goal.
    _, low, last = _run(ctl, Q0.copy(), 250, 0)
    assert low == np.inf and last.goal_error < 1e-3
    # A cloud around the goal, put in while the arm moves: it stops short, outside rho0.
    u = np.random.default_rng(1).normal(size=(3000, 3))
    ball = goal + 0.06 * u / np.linalg.norm(u, axis=1)[:, None]
    ctl.reset(Q0)
    q, low, last = _run(ctl, Q0.copy(), 250, 0,
                        {10: lambda: world.update_points("camera", ball)})
    st = p.robot.state(q)
    seen = Points(ball, 0.005).distances(st.seg_a, st.seg_b, p.robot.radii)[:, 0] - p.rho0
    assert 0.0 < low < REACH - p.rho0 and last.goal_error > 0.05
    # What the controller measured is the cloud's distance at its last tick's start.
    st0 = p.robot.state(last.evaluation.state.q)
    ref = Points(ball, 0.005).distances(st0.seg_a, st0.seg_b, p.robot.radii)[:, 0] - p.rho0
    near = ref < REACH - p.rho0
    np.testing.assert_allclose(last.evaluation.clearance.pairs[near, 0], ref[near],
                               atol=1e-12)
    assert seen.min() > 0.0
    # Put away (an empty frame): the arm goes on to the goal.
    _, _, last = _run(ctl, q, 250, 0, {0: lambda: world.update_points("camera", [])})
    assert last.goal_error < 1e-3


def test_scene_loads_points_and_files(tmp_path):
    pts = np.array([[0.5, 0.3, 0.4], [0.55, 0.3, 0.4]])
    np.save(tmp_path / "cloud.npy", pts)
    np.savetxt(tmp_path / "cloud.csv", pts, delimiter=",")
    base = {"robot": {"type": "urdf", "model": "panda", "q0": Q0.tolist()},
            "goal": {"position": [0.5, -0.2, 0.3]}}
    for entry in ({"points": pts.tolist()}, {"file": "cloud.npy"}, {"file": "cloud.csv"}):
        scene = scene_from_dict({**base, "obstacles": [{"type": "points", "radius": 0.01,
                                                         **entry}]},
                                path=tmp_path / "scene.toml")
        group = scene.problem.world.obstacles[0]
        assert type(group) is Points and group.radius == 0.01
        np.testing.assert_array_equal(group.points, pts)
        assert scene.config["obstacles"][0]["count"] == 2


BAD = [
    ({"points": [[0.5, 0.3, float("nan")]], "radius": 0.01}, "obstacles[0].points[0][2]",
     "must be finite"),
    ({"points": [[0.5, 0.3]], "radius": 0.01}, "obstacles[0].points[0]",
     "must have 3 numbers"),
    ({"points": 3, "radius": 0.01}, "obstacles[0].points", "must be an array of [x, y, z]"),
    ({"points": [[0.5, 0.3, 0.4]], "radius": 0.0}, "obstacles[0].radius",
     "must be finite and > 0 [m], got 0.0"),
    ({"points": [[0.5, 0.3, 0.4]], "radius": -1}, "obstacles[0].radius", "> 0 [m], got -1"),
    ({"points": [[0.5, 0.3, 0.4]]}, "obstacles[0].radius", "is required"),
    ({"radius": 0.01}, "obstacles[0].points", "exactly one of points"),
    ({"points": [], "file": "x.npy", "radius": 0.01}, "obstacles[0].points",
     "exactly one of points"),
    ({"file": "missing.npy", "radius": 0.01}, "obstacles[0].file", "cannot read point cloud"),
    ({"points": [], "radius": 0.01, "velocity": [0.1, 0, 0]}, "obstacles[0].velocity",
     "a point cloud cannot move"),
]


@pytest.mark.parametrize(("entry", "field", "text"), BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_bad_clouds_are_refused_in_one_line(entry, field, text, tmp_path):
    d = {"robot": {"type": "urdf", "model": "panda", "q0": Q0.tolist()},
         "goal": {"position": [0.5, -0.2, 0.3]},
         "obstacles": [{"type": "points", **entry}]}
    with pytest.raises(InputError) as info:
        scene_from_dict(d, path=tmp_path / "scene.toml")
    msg = str(info.value)
    assert info.value.field == field and text in msg and "\n" not in msg, msg


def test_unknown_key_lists_the_valid_ones():
    with pytest.raises(UnknownNameError) as info:
        scene_from_dict({"robot": {"type": "urdf", "model": "panda"},
                         "goal": {"position": [0.5, -0.2, 0.3]},
                         "obstacles": [{"type": "points", "points": [], "radius": 0.01,
                                        "radii": 2}]})
    assert "file, points, radius, type" in str(info.value) or all(
        k in str(info.value) for k in ("file", "points", "radius", "type"))


def test_update_points_refuses_bad_input():
    robot = load_robot("panda")
    world = World(robot, [Points(np.zeros((0, 3)), 0.01), Spheres(np.ones((1, 3)), 0.1)],
                  names=["cam", "ball"])
    for call, text in (
        (lambda: world.update_points("cam", np.zeros((4, 2))),
         "World.update_points.points: must be an (N, 3) array of numbers [m], got shape (4, 2)"),
        (lambda: world.update_points("cam", [[0.0, np.inf, 0.0]]),
         "World.update_points.points: must be finite numbers [m]"),
        (lambda: world.update_points("ball", np.zeros((1, 3))),
         "is a Spheres obstacle; valid kinds: Points"),
        (lambda: world.update_points("lidar", np.zeros((1, 3))), "lidar"),
        (lambda: world.update(velocities=np.ones((2, 3))),
         "obstacles[0] (cam) is a point cloud, which cannot move"),
    ):
        with pytest.raises(InputError) as info:
            call()
        assert text in str(info.value), str(info.value)
    layout = world.layout
    world.update_points("cam", np.ones((5, 3)))
    assert world.layout == layout + 1 and world.obstacles[0].points.shape == (5, 3)


def test_cli_exits_2_on_a_bad_cloud(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[robot]\ntype = "urdf"\nmodel = "panda"\n[goal]\nposition = [0.5, 0.0, '
                    '0.4]\n[[obstacles]]\ntype = "points"\npoints = [[0.5, 0.3, 0.4]]\n'
                    'radius = -0.01\n')
    out = subprocess.run([sys.executable, "-m", "newtonapf", "plan", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert "obstacles[0].radius" in out.stderr and "Traceback" not in out.stderr
