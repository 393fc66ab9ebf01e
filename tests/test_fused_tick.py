"""The compiled control tick equals the Python tick, its reference, command for command.

Both run the same controller on the same scene from the same state; the fused tick
(:mod:`newtonapf.control.fused`) must make the same decisions (kind, cuts) and send the
same commands (q, qd, qdd) tick after tick, among static and moving obstacles, with and
without the filter, for every method.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import build_problem
from newtonapf.control import Controller
from newtonapf.control.motion import ConstantVelocity, PathMotion, WorldMotion
from newtonapf.kernels import backend_name
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import load_scene

pytestmark = pytest.mark.skipif(backend_name() == "numpy",
                                reason="the fused tick needs the compiled kernels")


def _both(problem, motion, q0, ticks, rate, **kw):
    """Commands and kinds of the fused and the Python tick over the same run."""
    out = []
    for fused in (True, False):
        c = Controller(problem, rate=rate, fused=fused, **kw)
        assert (c.fused is not None) is fused
        q = q0.copy()
        cmds, kinds = [], []
        if motion is not None:
            motion.apply(0.0)
        for k in range(ticks):
            if motion is not None and c.filter is not None:
                c.filter.forecast = motion.forecast(k / rate, c.filter.horizon)
            c.step(q)
            q = c.command.q.copy()
            cmds.append(np.array([c.command.q, c.command.qd, c.command.qdd]))
            kinds.append(c.last.kind)
            if motion is not None:
                motion.apply((k + 1) / rate)
        out.append((np.array(cmds), kinds, c))
    return out


def _assert_same(a, b):
    (ca, ka, cta), (cb, kb, ctb) = a, b
    assert ka == kb
    print("max |diff| of q, qd, qdd:", np.abs(ca - cb).max(axis=(0, 2)))
    # The safety filter's QP is solved to 1e-12 on rows that the two ticks build with
    # different rounding; on nearly dependent rows its solution moves by up to 1e-8
    # relative per tick, which the jerk-limited generator carries on. Without the filter,
    # the ticks agree to the last digits.
    tol = np.array([1e-7, 1e-6, 1e-4]) if cta.filter is not None else np.full(3, 1e-9)
    for k, name in enumerate(("q", "qd", "qdd")):
        np.testing.assert_allclose(ca[:, k], cb[:, k], rtol=0, atol=tol[k], err_msg=name)
    for name in ("recoveries", "safe_stops", "evasions", "infeasible_ticks", "failures"):
        assert getattr(cta, name) == getattr(ctb, name), name


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
@pytest.mark.parametrize("filt", ["barrier", "none"])
def test_planar_fused_tick_equals_the_python_tick(method, filt):
    scene = load_scene("scenes/planar_dynamic.toml")
    a, b = _both(scene.problem, scene.motion, scene.q0, 400, 500.0, method=method,
                 filter=filt)
    _assert_same(a, b)


@pytest.mark.parametrize(("speed", "filt"), [(2.0, "barrier"), (4.0, "none")])
def test_planar_fused_tick_equals_the_python_tick_on_every_path(speed, filt):
    # A circle driven through the arm at 3.3 or 6.7 m/s: it enters the zone, and the
    # recovery, evade and safe-stop paths run beside the nominal one. (Slower, the arm
    # stays inside the zone for a hundred ticks, where rounding differences of 1e-17
    # grow chaotically to 1e-4: equal decisions, no longer equal digits.)
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    sc = build_problem(chain, np.array([[0.6, 0.55]]), 0.05, np.array([0.3, 0.9]), q0,
                       rho0=0.02, self_collision=False)
    start = sc.problem.world.obstacle_positions()[0]
    path = PathMotion(np.array([0.0, 0.3, 0.8]) / speed,
                      np.array([start, [0.1, 0.55], [-0.4, 0.55]]))
    motion = WorldMotion(sc.problem.world, {0: path})
    a, b = _both(sc.problem, motion, q0, 500, 500.0, filter=filt)
    _assert_same(a, b)
    assert len(set(a[1])) >= 3, set(a[1])


@pytest.mark.parametrize("name", ["panda_crossing", "iiwa_sweep"])
def test_spatial_fused_tick_equals_the_python_tick(name):
    pytest.importorskip("pinocchio")
    scene = load_scene(f"scenes/{name}.toml")
    a, b = _both(scene.problem, scene.motion, scene.q0, 150, 100.0)
    _assert_same(a, b)


def test_spatial_fused_tick_equals_the_python_tick_among_boxes():
    pytest.importorskip("pinocchio")
    scene = load_scene("scenes/iiwa_pose.toml")
    a, b = _both(scene.problem, None, scene.q0, 150, 100.0)
    _assert_same(a, b)


def _sweeping_sphere(allow: str | None = None):
    """Both ticks on iiwa_spheres with its first sphere moving at 0.6 m/s along -y."""
    pytest.importorskip("pinocchio")
    scene = load_scene("scenes/iiwa_spheres.toml")
    problem = scene.problem
    if allow is not None:
        problem.world.allow(allow, 0)
    start = problem.world.obstacle_positions()
    motion = WorldMotion(problem.world,
                         {0: ConstantVelocity(start[0], np.array([0.0, -0.6, 0.0]))})
    return _both(problem, motion, scene.q0, 120, 100.0)


def test_a_moving_sphere_equals_too():
    _assert_same(*_sweeping_sphere())


def test_an_allowed_moving_sphere_equals_too():
    # The sphere sweeps past the hand, which may touch it: neither tick builds a hard
    # or a soft row for that pair (the Python filter reads World.allowed, the fused
    # tick the obstacle table's flags), and both make the same decisions.
    _assert_same(*_sweeping_sphere(allow="iiwa_link_[67]"))


def test_a_joint_held_at_its_room_equals_too():
    # dynamic_fast's scene 0: a Panda whose fifth joint reaches its limit while spheres
    # come in (2.8 s in). Each joint's own cut-back (otg.within_room) keeps it moving in
    # both ticks; cutting the whole command instead had it stop 57 times, until a sphere
    # reached it.
    pytest.importorskip("pinocchio")
    from newtonapf.bench.draw import draw_scene
    from newtonapf.bench.suite import load_suite
    from newtonapf.scene.build import scene_from_dict

    suite = load_suite("suites/dynamic_fast.toml")
    sc = scene_from_dict(draw_scene(suite.family, suite.params, suite.seed, 0).scene)
    c = sc.control
    a, b = _both(sc.problem, sc.motion, sc.q0, 300, c.rate,
                 max_joint_velocity=c.max_joint_velocity,
                 max_joint_acceleration=c.max_joint_acceleration,
                 max_joint_jerk=c.max_joint_jerk)
    # 300 ticks among moving spheres carry the filter's QP rounding (see _assert_same)
    # to 1e-5 rad: the decisions, tick by tick, are what must be equal here.
    assert a[1] == b[1]
    for name in ("recoveries", "safe_stops", "evasions", "infeasible_ticks", "failures"):
        assert getattr(a[2], name) == getattr(b[2], name), name
    np.testing.assert_allclose(a[0][:, 0], b[0][:, 0], rtol=0, atol=1e-4)
    assert a[2].safe_stops == 0


def _route_run(scene, fused, ticks, rate, path_of):
    """Commands and kinds of a controller that follows a route from its second tick."""
    from newtonapf.control.route import RouteFallback
    from newtonapf.solver.run import SolverSettings

    fb = RouteFallback(scene.problem, lambda: scene.problem, SolverSettings(), stall_time=30.0)
    c = Controller(scene.problem, rate=rate, fused=fused, fallback=fb)
    q = scene.q0.copy()
    cmds, kinds, following = [], [], []
    for k in range(ticks):
        if k == 1:
            fb.follow(path_of(q), q)
        c.step(q)
        q = c.command.q.copy()
        cmds.append(np.array([c.command.q, c.command.qd, c.command.qdd]))
        kinds.append(c.last.kind)
        following.append(c.route_target is not None)
    fb.close()
    return np.array(cmds), kinds, c, following


@pytest.mark.parametrize("name", ["planar_dynamic", "iiwa_spheres"])
def test_a_route_is_followed_alike_on_both_ticks(name):
    """The fallback's waypoint as the displacement target: the fused tick takes it too."""
    if name != "planar_dynamic":
        pytest.importorskip("pinocchio")
    scene = load_scene(f"scenes/{name}.toml")
    scene.problem.world.update(scene.problem.world.obstacle_positions())  # held still

    ends = []

    def path_of(q):  # a straight joint route, 0.3 rad up in the first two joints
        end = q.copy()
        end[:2] += 0.3
        ends.append(end)
        return np.array([q, end])

    a = _route_run(scene, True, 120, 100.0, path_of)
    b = _route_run(scene, False, 120, 100.0, path_of)
    assert a[2].fused is not None and b[2].fused is None
    assert a[3] == b[3] and sum(a[3]) > 20  # a route was followed, on both, alike
    _assert_same(a[:3], b[:3])
    # The route drew the arm along it: nearer its end, its first two joints up.
    q_end = a[0][-1, 0]
    assert np.linalg.norm(q_end - ends[0]) < 0.9 * np.linalg.norm(scene.q0 - ends[0])
    assert np.all(q_end[:2] - scene.q0[:2] > 0.05)
