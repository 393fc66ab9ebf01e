"""The real-time controller: limits, recovery, methods, and the simulated loop."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import build_problem
from newtonapf.control import Controller, default_velocity_limits
from newtonapf.control.motion import ConstantVelocity, WorldMotion
from newtonapf.control.simulate import simulate, simulation_summary, write_simulation_csv
from newtonapf.control.velocity import full_speed, scale_to_limits
from newtonapf.errors import InputError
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


def test_newton_command_is_the_damped_newton_direction_at_the_velocity_limit(test2):
    problem = test2.problem
    c = Controller(problem, rate=100.0, max_joint_velocity=0.5)
    q = test2.q0
    qdot = c.step(q)
    ev = problem.evaluate(q)
    d = newton_step(problem.model(ev), Damping(lambda_max=0.0)).dq
    # Parallel to the Newton direction, and the fastest joint exactly at 0.5 rad/s.
    cos = qdot @ d / (np.linalg.norm(qdot) * np.linalg.norm(d))
    assert cos == pytest.approx(1.0, abs=1e-12)
    assert np.max(np.abs(qdot)) == pytest.approx(0.5, rel=1e-12)


def test_gd_command_is_minus_the_gradient(test2):
    problem = test2.problem
    c = Controller(problem, rate=100.0, method="gd", max_joint_velocity=0.5)
    qdot = c.step(test2.q0)
    g = problem.model(problem.evaluate(test2.q0), hessian=False).g
    np.testing.assert_allclose(qdot / np.linalg.norm(qdot), -g / np.linalg.norm(g), atol=1e-12)


def test_momentum_at_beta_zero_is_gd_and_otherwise_remembers(test2):
    problem = test2.problem
    runs = {}
    for name, kw in {"gd": {"method": "gd"}, "m0": {"method": "momentum", "beta": 0.0},
                     "m9": {"method": "momentum", "beta": 0.9}}.items():
        c = Controller(problem, rate=1000.0, max_joint_velocity=50.0, **kw)
        q, out = test2.q0.copy(), []
        for _ in range(5):
            qd = c.step(q)
            out.append(qd)
            q = q + qd * c.dt
        runs[name] = np.array(out)
    np.testing.assert_allclose(runs["m0"], runs["gd"], rtol=0, atol=1e-12)
    assert not np.allclose(runs["m9"][1:], runs["gd"][1:])
    # Unsaturated heavy ball: dq_k = (beta dq_(k-1) - g_k) / 2^cuts.
    c = Controller(problem, rate=1000.0, max_joint_velocity=1e9, method="momentum", beta=0.9)
    q, prev = test2.q0.copy(), None
    for _ in range(6):
        g = problem.model(problem.evaluate(q), hessian=False).g
        dq = c.step(q) * c.dt
        expect = (-g if prev is None else 0.9 * prev - g) * 0.5**c.last.cuts
        np.testing.assert_allclose(dq, expect, rtol=1e-12, atol=1e-15)
        prev, q = dq, q + dq


def test_acceleration_limit_is_honoured(test2):
    c = Controller(test2.problem, rate=1000.0, max_joint_velocity=1.0, max_joint_acceleration=5.0)
    q, prev = test2.q0.copy(), np.zeros(test2.problem.nq)
    for _ in range(50):
        qd = c.step(q)
        assert np.all(np.abs(qd - prev) <= 5.0 * c.dt + 1e-12)
        assert np.all(np.abs(qd) <= 1.0 + 1e-12)
        prev, q = qd, q + qd * c.dt
    assert np.max(np.abs(prev)) == pytest.approx(min(1.0, 50 * 5.0 * c.dt), rel=1e-9)


def test_default_velocity_limits():
    chain = PlanarChain(0.2, n_links=4)
    np.testing.assert_array_equal(default_velocity_limits(chain), np.ones(4))
    pytest.importorskip("pinocchio")
    from newtonapf.robots import load_robot

    iiwa = load_robot("iiwa14")
    np.testing.assert_array_equal(default_velocity_limits(iiwa), iiwa.velocity_limit)
    assert np.all(iiwa.velocity_limit < 10.0)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"rate": 0.0}, "control.rate"), ({"method": "bfgs"}, "control.method"),
     ({"max_joint_velocity": -1.0}, "control.max_joint_velocity"),
     ({"max_joint_velocity": [1.0, 2.0]}, "control.max_joint_velocity"),
     ({"max_joint_acceleration": np.nan}, "control.max_joint_acceleration")],
)
def test_bad_controller_arguments(test2, kwargs, key):
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        Controller(test2.problem, **kwargs)


def _pushed(rho0=0.02):
    chain = PlanarChain(0.25, n_links=4)
    q0 = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    scene = build_problem(chain, np.array([[0.3, 0.5]]), 0.05, np.array([0.2, 0.9]), q0,
                          rho0=rho0, self_collision=False)
    return scene


def test_a_tick_inside_a_forbidden_zone_recovers_without_raising():
    sc = _pushed()
    problem = sc.problem
    c = Controller(problem, rate=1000.0)
    q = sc.q0.copy()
    c.step(q)
    # Teleport the obstacle into link 2 (the link lies on x = 0, y in [0.25, 0.5]).
    problem.world.update(np.array([[0.05, 0.4]]))
    before = problem.evaluate(q).clearance.minimum
    assert before <= 0.0
    qdot = c.step(q)
    assert np.all(np.isfinite(qdot)) and np.any(qdot)
    assert c.recoveries == 1 and c.last.recovery
    assert np.max(np.abs(qdot) / c.max_joint_velocity) == pytest.approx(1.0)
    # The recovery direction raises the clearance: follow it until clear again.
    for _ in range(400):
        q = q + qdot * c.dt
        qdot = c.step(q)
        if not c.last.recovery:
            break
    assert not c.last.recovery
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
    path = tmp_path / "traj.csv"
    write_simulation_csv(path, res)
    rows = path.read_text().splitlines()
    assert rows[0] == "t," + ",".join(f"q{i + 1}" for i in range(15))
    assert rows[1].startswith("0.0,")
    assert len(rows) == res.q.shape[0] + 1


def test_hold_runs_the_whole_duration_and_stays_at_the_goal(test2):
    c = Controller(test2.problem, rate=200.0)
    res = simulate(test2.problem, test2.q0, c, duration=8.0, hold=True, tolerance=0.02)
    assert res.reason == "duration" and res.converged
    assert res.ticks == 1600
    assert res.time_to_goal is not None and res.time_to_goal < 8.0
    late = res.t >= res.time_to_goal + 1.0
    assert np.all(res.error[late] < 0.02)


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
    np.testing.assert_allclose(res.q[-1], res.q[-2] + res.qdot[-1] * c.dt)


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
