"""Issue 15's tests on a Panda: a 1.0 m/s sphere at the elbow, and an infeasible tick.

The arm must move before the sphere enters the influence distance rho1 of any link, and
keep rho0 for the whole run; with the prediction off (``control.horizon = 0``) the same
scene is violated, so the prediction is what saves it. Clearances are brute force
(tests/brute.py) with the sphere where its constant velocity puts it at each tick.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from brute import link_sphere_distances
from newtonapf.control.simulate import simulate
from newtonapf.scene import scene_from_dict
from newtonapf.scene.load import read_toml

pin = pytest.importorskip("pinocchio")

RADIUS = 0.1  # [m]
SPEED = 1.0  # [m/s]


def _run(horizon: float, fused: bool = True):
    d = copy.deepcopy(read_toml("scenes/panda_crossing.toml"))
    from newtonapf.robots import load_robot

    robot = load_robot("panda")
    q0 = np.array(d["robot"]["q0"])
    state = robot.state(q0)
    elbow = state.T_world_joint[4, :3, 3]  # the origin of joint 4
    # From the side (+y), 1 m away: it reaches the elbow at t = 1 s.
    u = np.array([0.0, 1.0, 0.0])
    start = elbow + u
    d["obstacles"] = [{"type": "sphere", "center": start.tolist(), "radius": RADIUS,
                       "velocity": (-SPEED * u).tolist()}]
    quat = pin.Quaternion(state.R_world_ee)
    d["goal"] = {"position": state.p_world_ee.tolist(),
                 "orientation": [quat.w, quat.x, quat.y, quat.z],
                 "tolerance": 0.01, "orientation_tolerance": 0.02}
    d["control"] = {"rate": 100, "duration": 2.0, "hold": True, "horizon": horizon}
    scene = scene_from_dict(d)
    ctl = scene.controller()
    assert ctl.filter is not None and ctl.filter.horizon == horizon
    assert ctl.fused is not None  # the scene's controller runs the compiled tick
    if not fused:
        ctl.fused = None  # the same controller on its Python tick, the reference
    res = simulate(scene.problem, scene.q0, ctl, motion=scene.motion, duration=2.0, hold=True,
                   tolerance=0.01)
    rho = np.array([
        link_sphere_distances(*_segments(robot, q), robot.radii, (start - SPEED * u * t)[None],
                              np.array([RADIUS])).min()
        for q, t in zip(res.q, res.t, strict=True)])
    return scene, res, rho


def _segments(robot, q):
    s = robot.state(q)
    return s.seg_a, s.seg_b


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])
def test_a_fast_sphere_at_the_elbow_is_avoided_because_it_is_predicted(fused):
    scene, res, rho = _run(horizon=0.5, fused=fused)
    rho0 = scene.problem.rho0
    rho1 = scene.config["field"]["rho1"]
    assert res.ticks == 200
    within = np.nonzero(rho < rho1)[0]
    assert within.size, "the sphere never came near: not the scene meant"
    moved = np.nonzero(np.max(np.abs(res.qd_cmd[1:]), axis=1) > 1e-3)[0]
    assert moved.size
    # The command's row k + 1 ends tick k, which starts at res.t[k].
    assert res.t[moved[0]] < res.t[within[0]], (res.t[moved[0]], res.t[within[0]])
    # rho0 kept at every tick (brute force), and by the run's own exact record.
    assert rho.min() - rho0 > 0.0, rho.min()
    assert res.violations == 0 and res.min_clearance > 0.0
    # Without the prediction the same sphere gets inside rho0.
    _, blind, rho_blind = _run(horizon=0.0, fused=fused)
    assert rho_blind.min() - rho0 < 0.0
    assert blind.violations > 0


def _sphere_at_elbow(gap: float, speed: float):
    """The Panda at panda_crossing's start, a sphere on the elbow's +y side coming in.

    The sphere's centre is on the line y through the elbow, placed (by bisection on the
    problem's own clearance) so that the arm's smallest clearance is ``gap`` [m].
    """
    from newtonapf.robots import load_robot

    d = copy.deepcopy(read_toml("scenes/panda_crossing.toml"))
    robot = load_robot("panda")
    elbow = robot.state(np.array(d["robot"]["q0"])).T_world_joint[4, :3, 3]
    u = np.array([0.0, 1.0, 0.0])
    d["obstacles"] = [{"type": "sphere", "center": (elbow + 0.6 * u).tolist(),
                       "radius": RADIUS, "velocity": (-speed * u).tolist()}]
    d["control"] = {"rate": 1000}
    sc = scene_from_dict(d)
    world = sc.problem.world
    lo, hi = 0.0, 0.6
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        world.update(positions=(elbow + mid * u)[None])
        c = sc.problem.evaluate(sc.q0, value=False).clearance.minimum
        lo, hi = (mid, hi) if c < gap else (lo, mid)
    world.update(positions=(elbow + hi * u)[None])
    return sc


@pytest.mark.parametrize("fused", [True, False], ids=["fused", "python"])
def test_an_infeasible_tick_on_a_panda_is_counted_and_its_command_sent(fused):
    # 30 mm of clearance closing at 3 m/s: no joint speed within the Panda's limits opens
    # it that fast, the hard row cannot be met. At 0.05 m/s the same tick is feasible.
    from newtonapf.control import Controller

    for speed, infeasible in ((3.0, 1), (0.05, 0)):
        sc = _sphere_at_elbow(0.03, speed)
        ev = sc.problem.evaluate(sc.q0)
        assert ev.clearance.minimum == pytest.approx(0.03, abs=1e-6)
        c = Controller(sc.problem, rate=1000.0, fused=fused)
        assert (c.fused is not None) is fused
        qd = c.step(sc.q0)
        assert c.infeasible_ticks == infeasible, speed
        assert np.all(np.isfinite(qd)) and np.any(qd != 0.0)
    # The least-violating target of the fast tick moves the closest point away.
    sc = _sphere_at_elbow(0.03, 3.0)
    c = Controller(sc.problem, rate=1000.0, fused=fused)
    c.step(sc.q0)
    ev = sc.problem.evaluate(sc.q0)
    con = ev.prox.obstacle
    k = int(np.argmin(con.rho))
    jac = ev.state.point_jacobians(con.link[k:k + 1], con.point[k:k + 1])[0]
    assert con.normal[k] @ (jac @ c.last.target) > 0.0
