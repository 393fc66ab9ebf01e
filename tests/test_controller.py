"""The real-time controller: the command law, its limits, recovery, and the simulated loop."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import build_problem
from newtonapf.control import Controller, default_limits, default_velocity_limits
from newtonapf.control.law import braking_speed, full_speed, scale_to_limits
from newtonapf.control.limits import DEFAULT_ACCELERATION, DEFAULT_JERK
from newtonapf.control.motion import ConstantVelocity, PathMotion, WorldMotion
from newtonapf.control.simulate import (
    simulate,
    simulation_summary,
    velocity_reversals,
    write_simulation_csv,
)
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kernels import otg
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import load_scene
from newtonapf.solver.newton import Damping, newton_step


@pytest.fixture
def test2():
    return load_scene("scenes/paper_test2.toml")


def test_scale_to_limits_keeps_the_direction_and_meets_the_tightest_bound():
    dq = np.array([0.3, -0.1, 0.05])
    lim = np.array([0.1, 0.2, 0.01])
    out = scale_to_limits(dq, lim)
    # Joint 3 is the tightest (ratio 5): it ends exactly at its bound.
    np.testing.assert_allclose(out, dq / 5.0)
    assert np.all(np.abs(out) <= lim + 1e-15)
    small = np.array([0.01, 0.0, 0.001])
    np.testing.assert_array_equal(scale_to_limits(small, lim), small)
    np.testing.assert_allclose(np.max(np.abs(full_speed(small, lim)) / lim), 1.0)


def test_braking_speed_stops_exactly_within_the_room():
    # From that speed (a = 0) the generator's stop covers exactly the room.
    amax, jmax = np.array([10.0, 7.5, 2.0]), np.array([5000.0, 3750.0, 10.0])
    for room in (1e-5, 0.01, 0.3, 2.0):
        v = braking_speed(np.full(3, room), amax, jmax)
        track = np.zeros((3, otg.TRACK_ROWS, 5))
        nseg = np.zeros(3, dtype=np.int64)
        p1, v1, a1 = np.empty(3), np.empty(3), np.empty(3)
        otg.build_track(np.zeros(3), v, np.zeros(3), v, amax, jmax, 1e-9, track, nseg, p1, v1,
                        a1)
        lo, hi = np.empty(3), np.empty(3)
        otg.extent(track, nseg, lo, hi)
        np.testing.assert_allclose(hi, room, rtol=1e-6)
    assert np.all(braking_speed(np.array([-1.0, 0.0]), amax[:2], jmax[:2]) == 0.0)


def _law_only(problem, **kw):
    return Controller(problem, filter="none", **kw)


def test_the_target_is_the_gain_times_the_newton_direction_within_the_speed_limit(test2):
    problem = test2.problem
    q = test2.q0
    ev = problem.evaluate(q)
    d = newton_step(problem.model(ev), Damping(lambda_max=0.0)).dq
    for gain in (0.5, 5.0):
        c = _law_only(problem, rate=100.0, max_joint_velocity=0.5, gain=gain)
        qd = c.step(q)
        expect = scale_to_limits(gain * d, np.full(problem.nq, 0.5))
        np.testing.assert_allclose(c.last.target, expect, rtol=1e-9, atol=1e-12)
        # The command is the generator's first tick from rest toward that target.
        lim = c.limits
        p1, v1, a1 = np.empty(problem.nq), np.empty(problem.nq), np.empty(problem.nq)
        otg.step(q, np.zeros(problem.nq), np.zeros(problem.nq), expect, lim.acceleration,
                 lim.jerk, c.dt, p1, v1, a1)
        np.testing.assert_allclose(qd, v1, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c.command.q, p1, rtol=0, atol=1e-15)


def test_gd_target_is_minus_the_gradient_times_the_gain(test2):
    problem = test2.problem
    c = _law_only(problem, rate=100.0, method="gd", max_joint_velocity=1e3, gain=2.0)
    c.step(test2.q0)
    g = problem.model(problem.evaluate(test2.q0), hessian=False).g
    np.testing.assert_allclose(c.last.target, -2.0 * g, rtol=1e-12)


def test_momentum_at_beta_zero_is_gd_and_otherwise_remembers(test2):
    problem = test2.problem
    runs = {}
    for name, kw in {"gd": {"method": "gd"}, "m0": {"method": "momentum", "beta": 0.0},
                     "m9": {"method": "momentum", "beta": 0.9}}.items():
        c = _law_only(problem, rate=1000.0, max_joint_velocity=50.0, **kw)
        q, out = test2.q0.copy(), []
        for _ in range(5):
            c.step(q)
            out.append(c.last.target)
            q = c.command.q.copy()
        runs[name] = np.array(out)
    np.testing.assert_allclose(runs["m0"], runs["gd"], rtol=0, atol=1e-12)
    assert not np.allclose(runs["m9"][1:], runs["gd"][1:])


def _run(controller, problem, q, ticks, motion=None):
    """Step a controller kinematically; the commanded (qd, qdd) of every tick."""
    qd, qdd = [np.zeros(problem.nq)], [np.zeros(problem.nq)]
    if motion is not None:
        motion.apply(0.0)
    for k in range(ticks):
        controller.step(q)
        q = controller.command.q.copy()
        qd.append(controller.command.qd.copy())
        qdd.append(controller.command.qdd.copy())
        if motion is not None:
            motion.apply((k + 1) * controller.dt)
    return q, np.array(qd), np.array(qdd)


def _within_limits(c, qd, qdd):
    lim, dt = c.limits, c.dt
    assert np.all(np.abs(qd) <= lim.velocity * (1 + 1e-12))
    assert np.all(np.abs(np.diff(qd, axis=0)) <= lim.acceleration * dt * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(qdd) <= lim.acceleration * (1 + 1e-12))
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= lim.jerk * dt * (1 + 1e-9) + 1e-9)


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_every_tick_is_within_the_velocity_acceleration_and_jerk_limits(test2, rate):
    c = Controller(test2.problem, rate=rate, max_joint_velocity=1.0, max_joint_acceleration=5.0,
                   max_joint_jerk=400.0)
    _, qd, qdd = _run(c, test2.problem, test2.q0.copy(), int(0.6 * rate))
    _within_limits(c, qd, qdd)
    # Smooth, not bang-bang: the speed builds up within the acceleration limit.
    assert np.max(np.abs(qd[1])) <= 5.0 / rate + 1e-12
    assert np.max(np.abs(qd)) > 0.5


def test_default_limits_are_the_makers_or_documented():
    chain = PlanarChain(0.2, n_links=4)
    np.testing.assert_array_equal(default_velocity_limits(chain), np.ones(4))
    lim = default_limits(chain)
    np.testing.assert_array_equal(lim.acceleration, np.full(4, DEFAULT_ACCELERATION))
    np.testing.assert_array_equal(lim.jerk, np.full(4, DEFAULT_JERK))
    pytest.importorskip("pinocchio")
    from newtonapf.robots import load_robot

    panda = load_robot("panda")
    lim = default_limits(panda)
    np.testing.assert_array_equal(lim.velocity, panda.velocity_limit)
    np.testing.assert_array_equal(lim.acceleration, [15, 7.5, 10, 12.5, 15, 20, 20])
    np.testing.assert_array_equal(lim.jerk, [7500, 3750, 5000, 6250, 7500, 10000, 10000])
    iiwa = load_robot("iiwa14")
    np.testing.assert_array_equal(default_limits(iiwa).velocity, iiwa.velocity_limit)
    assert np.all(iiwa.velocity_limit < 10.0)
    c = Controller(_pushed().problem, max_joint_jerk=[1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(c.limits.jerk, [1.0, 2.0, 3.0, 4.0])


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"rate": 0.0}, "control.rate"), ({"method": "bfgs"}, "control.method"),
     ({"max_joint_velocity": -1.0}, "control.max_joint_velocity"),
     ({"max_joint_velocity": [1.0, 2.0]}, "control.max_joint_velocity"),
     ({"max_joint_acceleration": np.nan}, "control.max_joint_acceleration"),
     ({"max_joint_jerk": 0.0}, "control.max_joint_jerk"),
     ({"gain": 0.0}, "control.gain"), ({"gain": np.inf}, "control.gain"),
     ({"law": "bangbang"}, "control.law"), ({"filter": "qp"}, "control.filter"),
     ({"horizon": -0.1}, "control.horizon")],
)
def test_bad_controller_arguments(test2, kwargs, key):
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        Controller(test2.problem, **kwargs)
    if key in ("control.law", "control.filter", "control.method"):
        with pytest.raises(UnknownNameError):
            Controller(test2.problem, **kwargs)


def _pushed(rho0=0.02):
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    scene = build_problem(chain, np.array([[0.3, 0.5]]), 0.05, np.array([0.2, 0.9]), q0,
                          rho0=rho0, self_collision=False)
    return scene


def test_a_tick_inside_a_forbidden_zone_recovers_within_the_limits():
    sc = _pushed()
    problem = sc.problem
    c = Controller(problem, rate=1000.0)
    q = sc.q0.copy()
    c.step(q)
    q = c.command.q.copy()
    # Teleport the obstacle into link 2 (the link lies on x = 0, y in [0.25, 0.5]).
    problem.world.update(np.array([[0.05, 0.4]]))
    before = problem.evaluate(q).clearance.minimum
    assert before <= 0.0
    prev_qd, prev_qdd = c.command.qd.copy(), c.command.qdd.copy()
    qdot = c.step(q)
    assert np.all(np.isfinite(qdot)) and c.last.kind == "recovery"
    assert c.recoveries == 1 and c.last.recovery
    # Its target is full speed along the retreat, reached through the generator.
    assert np.max(np.abs(c.last.target) / c.max_joint_velocity) == pytest.approx(1.0)
    assert np.all(np.abs(qdot - prev_qd) <= c.limits.acceleration * c.dt * (1 + 1e-9))
    assert np.all(np.abs(c.command.qdd - prev_qdd) <= c.limits.jerk * c.dt * (1 + 1e-9))
    # Following it raises the clearance until clear again.
    for _ in range(600):
        q = c.command.q.copy()
        c.step(q)
        if c.last.kind != "recovery":
            break
    assert c.last.kind != "recovery"
    assert problem.evaluate(q).clearance.minimum > before
    assert problem.evaluate(q).clearance.safe


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
def test_simulate_reaches_the_goal_of_test2_without_violations(test2, method, tmp_path):
    c = Controller(test2.problem, rate=500.0, method=method)
    res = simulate(test2.problem, test2.q0, c, duration=20.0, tolerance=0.02)
    s = simulation_summary(res)
    assert s["reason"] == "goal" and s["converged"]
    assert s["violations"] == 0 and s["recoveries"] == 0
    assert s["min_clearance"] > 0
    assert s["final_error"] < 0.02
    assert s["max_joint_speed"] <= 1.0 + 1e-12
    assert s["ticks"] == res.q.shape[0] - 1
    assert s["time_to_goal"] == pytest.approx(res.t[-1])
    lim = c.limits.as_dict()
    assert s["limits"] == lim
    assert all(a <= b * (1 + 1e-9) for a, b in zip(s["peak_joint_acceleration"],
                                                  lim["acceleration"], strict=True))
    assert all(a <= b * (1 + 1e-9) for a, b in zip(s["peak_joint_jerk"], lim["jerk"],
                                                  strict=True))
    path = tmp_path / "traj.csv"
    write_simulation_csv(path, res)
    rows = path.read_text().splitlines()
    nq = 15
    assert rows[0] == "t," + ",".join(
        [f"q{i + 1}" for i in range(nq)] + [f"qd{i + 1}" for i in range(nq)]
        + [f"qdd{i + 1}" for i in range(nq)])
    assert rows[1].startswith("0.0,")
    assert len(rows) == res.q.shape[0] + 1
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    # The file is the commanded trajectory: its velocities integrate its positions.
    dq = np.diff(data[:, 1:1 + nq], axis=0)
    mean_v = 0.5 * (data[1:, 1 + nq:1 + 2 * nq] + data[:-1, 1 + nq:1 + 2 * nq])
    np.testing.assert_allclose(dq, mean_v * c.dt, atol=np.max(lim["jerk"]) * c.dt**3)


def test_at_a_static_goal_the_command_settles_with_no_limit_cycle(test2):
    c = Controller(test2.problem, rate=1000.0)
    res = simulate(test2.problem, test2.q0, c, duration=8.0, hold=True, tolerance=0.02)
    assert res.converged and res.reason == "duration"
    late = res.t[1:] >= res.time_to_goal + 3.0
    assert late.any()
    assert np.max(np.abs(res.qdot[late])) < 1e-3
    # And it keeps decaying: no cycle holds the speed up.
    last = res.t[1:] >= res.t[-1] - 0.5
    assert np.max(np.abs(res.qdot[last])) < 0.1 * np.max(np.abs(res.qdot[late]))
    s = simulation_summary(res)
    assert max(s["velocity_reversals"]) <= 10, s["velocity_reversals"]
    assert s["time_at_goal"] == pytest.approx(8.0 - res.time_to_goal, abs=0.01)


def test_the_legacy_law_is_bang_bang_and_the_tracking_law_is_not(test2):
    # The law kept as the baseline jumps to full speed in one tick (an acceleration of
    # v_max / dt); the tracking law's first tick changes the speed by at most a dt.
    problem = test2.problem
    first = {}
    for law in ("legacy", "tracking"):
        c = Controller(problem, rate=1000.0, law=law)
        first[law] = float(np.max(np.abs(c.step(test2.q0)) / c.limits.velocity))
    assert first["legacy"] == pytest.approx(1.0)
    assert first["tracking"] <= DEFAULT_ACCELERATION * 1e-3 + 1e-12


def test_a_held_run_pushed_off_the_goal_is_not_converged():
    # The arm reaches its goal, then a circle on a path comes and stays where the end
    # effector was: the run ends away from the goal, so it has not converged.
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, -0.3, -0.3, -0.3])
    goal = chain.state(q0).p_world_ee + np.array([0.05, 0.0])
    sc = build_problem(chain, np.array([[1.5, 1.5]]), 0.05, goal, q0, rho0=0.02,
                       self_collision=False)
    problem = sc.problem
    start = problem.world.obstacle_positions()[0]
    path = PathMotion(np.array([0.0, 1.0, 2.0]), np.array([start, start, goal]))
    motion = WorldMotion(problem.world, {0: path})
    c = Controller(problem, rate=200.0)
    res = simulate(problem, q0, c, motion=motion, duration=4.0, hold=True, tolerance=0.01)
    assert res.time_to_goal is not None and res.time_to_goal < 1.0
    assert res.reason == "duration" and not res.converged
    assert res.error[-1] > 0.01 and res.violations == 0
    s = simulation_summary(res)
    assert s["converged"] is False and s["time_to_goal"] == res.time_to_goal
    assert 0.0 < s["time_at_goal"] < 4.0 - res.time_to_goal
    # Without the intruder the same held run ends at the goal.
    motion2 = WorldMotion(problem.world, {0: ConstantVelocity(start, np.zeros(2))})
    res2 = simulate(problem, q0, Controller(problem, rate=200.0), motion=motion2,
                    duration=4.0, hold=True, tolerance=0.01)
    assert res2.converged


def test_simulate_moves_the_obstacles_by_the_motion(test2):
    problem = test2.problem
    start = problem.world.obstacle_positions()
    motion = WorldMotion(problem.world, {5: ConstantVelocity(start[5], np.array([0.0, -0.1]))})
    c = Controller(problem, rate=100.0)
    res = simulate(problem, test2.q0, c, motion=motion, duration=0.5, tolerance=1e-9)
    assert res.reason == "duration"
    np.testing.assert_allclose(problem.world.obstacle_positions()[5], start[5] + [0.0, -0.05])


def test_interrupt_keeps_the_ticks_so_far(test2):
    c = Controller(test2.problem, rate=1000.0)

    seen = []

    def stop(report):
        seen.append(report.iteration)
        raise KeyboardInterrupt

    res = simulate(test2.problem, test2.q0, c, duration=50.0, progress=stop)
    assert res.reason == "interrupted"
    # Every command applied before the interrupt is kept, with the state it led to.
    assert res.ticks == seen[0] and res.q.shape[0] == seen[0] + 1
    np.testing.assert_allclose(res.q[-1], res.q_cmd[-1])


def test_set_goal_retargets_the_controller(test2):
    problem = test2.problem
    c = Controller(problem, rate=500.0)
    res = simulate(problem, test2.q0, c, duration=20.0, tolerance=0.02)
    assert res.converged
    problem.set_goal(np.array([0.0, 2.8]))
    q = res.q[-1]
    res2 = simulate(problem, q, c, duration=20.0, tolerance=0.02)
    assert res2.converged
    np.testing.assert_allclose(problem.goal_error(problem.evaluate(res2.q[-1]).state)[0],
                               res2.error[-1])
    assert np.linalg.norm(problem.robot.state(res2.q[-1]).p_world_ee - [0.0, 2.8]) < 0.02
    with pytest.raises(InputError, match="goal.position"):
        problem.set_goal(np.array([0.1, np.nan]))
    with pytest.raises(InputError, match="goal.orientation"):
        problem.set_goal(orientation=np.array([1.0, 0, 0, 0]))


def test_simulation_min_clearance_is_exact_at_the_ticks():
    # The recorded per-tick minimum bounds far self pairs from below (bounding spheres);
    # the summary's minimum is the exact one, with the obstacles where they were.
    from newtonapf.summary import exact_clearances

    scene = load_scene("scenes/panda_crossing.toml")
    problem = scene.problem
    c = Controller(problem, rate=200.0)
    res = simulate(problem, scene.q0, c, motion=scene.motion, duration=0.4, tolerance=1e-9)
    exact, own = np.inf, np.inf
    for t, q in zip(res.t, res.q, strict=True):
        scene.motion.apply(t)
        o, s = exact_clearances(problem, q)
        exact = min(exact, float(o.min()), float(s.min()))
        own = min(own, float(s.min()))
    s = simulation_summary(res)
    assert s["min_clearance"] == pytest.approx(exact, abs=1e-12)
    assert s["min_self_clearance"] == pytest.approx(own, abs=1e-12)
    assert res.self_clearance.min() <= own + 1e-12


def test_velocity_reversals_count_sign_changes_above_the_floor():
    qd = np.array([[0.5, 0.0], [1e-4, 0.0], [-0.5, 0.0], [-0.2, 0.0], [0.3, 0.0], [0.0, 0.0]])
    assert velocity_reversals(qd) == [2, 0]
    assert velocity_reversals(qd, floor=0.4) == [1, 0]


def test_print_of_a_tick_report_is_one_short_line(test2):
    c = Controller(test2.problem, rate=100.0)
    c.step(test2.q0)
    text = repr(c.last)
    assert "\n" not in text and len(text) < 200
    assert "goal_error" in text and "kind='nominal'" in text
