"""The controller's global fallback: a route planned in the background, followed by the tick.

The scene is the planner's U trap (tests/test_planning_fallback.py) with a circle
drifting past below the arm: the reactive controller stalls on the far side of the U,
0.57 m from the goal, however long it runs; with ``solver.fallback = "ompl"`` it plans
a route after ``control.stall_time`` of no progress, follows it round the U and ends at
the goal, with every tick clear.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from newtonapf.cli import main
from newtonapf.control.route import (
    END_TOLERANCE,
    WAYPOINT_SPACING,
    WAYPOINT_TOLERANCE,
    Route,
    StallTimer,
)
from newtonapf.control.simulate import simulate, simulation_summary
from newtonapf.errors import InputError
from newtonapf.planning.path import first_unsafe_segment
from newtonapf.scene import scene_from_dict
from test_cli import write_scene
from test_planning_fallback import U_TRAP

RATE = 100.0
"""Control rate of these runs [Hz] (the trap is slow: a few hundred ticks a second)."""


def moving_trap(fallback: str = "ompl", stall_time: float = 1.0) -> dict:
    d = copy.deepcopy(U_TRAP)
    d["solver"] = {"fallback": fallback, "global_time": 20.0}
    d["obstacles"].append({"type": "circle", "center": [0.9, -0.2], "radius": 0.05,
                           "velocity": [0.0, 0.02]})
    d["control"] = {"rate": RATE, "stall_time": stall_time}
    return d


def run(scene, duration: float):
    controller = scene.controller()
    result = simulate(scene.problem, scene.q0, controller, scene.motion, duration=duration,
                      tolerance=scene.settings.tolerance)
    return controller, result, simulation_summary(result)


@pytest.fixture(scope="module")
def rescued():
    scene = scene_from_dict(moving_trap())
    return (scene, *run(scene, 40.0))


def test_without_the_fallback_the_controller_stalls_in_the_trap() -> None:
    scene = scene_from_dict(moving_trap("none"))
    controller, result, s = run(scene, 4.0)
    assert controller.fallback is None
    assert not result.converged and result.reason == "duration"
    assert s["final_error"] > 0.5 and s["violations"] == 0
    # Stuck: the last two seconds moved the goal frame by less than a millimetre.
    assert abs(result.error[-1] - result.error[-int(2 * RATE)]) < 1e-3
    assert s["fallback_used"] is False and s["replans"] == 0
    assert s["global_planning_time"] is None and s["global_path_length"] is None


def test_the_fallback_ends_at_the_goal_round_the_trap(rescued) -> None:
    scene, controller, result, s = rescued
    assert result.converged and result.reason == "goal", s
    assert s["violations"] == 0 and s["min_clearance"] > 0.0
    assert s["fallback_used"] is True and controller.route_ticks > 0
    assert s["global_path_length"] > 0.0 and s["global_planning_time"] > 0.0
    assert controller.fallback.error is None


def test_the_plan_is_asked_for_exactly_stall_time_after_the_last_progress(rescued) -> None:
    scene, controller, result, s = rescued
    asked = controller.fallback.asked[0]
    # The last time before then that the goal error fell 1 mm below its best so far.
    best, since = math.inf, 0.0
    for t, e in zip(result.t, result.error, strict=True):
        if t >= asked:
            break
        if e < best - 1e-3:
            best, since = e, t
    stall = scene.control.stall_time
    assert since + stall - 1e-9 <= asked <= since + stall + 1.0 / RATE + 1e-9
    assert result.error[int(round(asked * RATE))] > 0.5  # stalled far from the goal


def test_a_blocked_route_is_planned_again_and_the_arm_still_ends_at_the_goal(rescued) -> None:
    """A route straight through the U (as if the world had changed after the plan): the
    arm stops at the wall, makes no progress toward its waypoint for stall_time, plans
    again from there, and follows the new route to the goal."""
    scene0, _, done, _ = rescued
    scene = scene_from_dict(moving_trap(stall_time=0.5))
    blocked = np.array([scene.q0, done.q[-1]])
    assert first_unsafe_segment(scene.problem, blocked) is not None  # it crosses the U
    controller = scene.controller()
    fallback = controller.fallback
    controller.reset(scene.q0)
    fallback.follow(blocked, scene.q0)
    q = scene.q0.copy()
    clearance, reached = math.inf, False
    for tick in range(int(40 * RATE)):
        scene.motion.apply(tick / RATE)
        fallback.wait_real_time()
        controller.step(q)
        clearance = min(clearance, controller.last.clearance)
        q = controller.command.q.copy()
        err = float(np.linalg.norm(scene.problem.attraction.error(scene.problem.robot.state(q))))
        if err < scene.settings.tolerance:
            reached = True
            break
    fallback.close()
    assert fallback.replans >= 1 and fallback.plans >= 1 and fallback.routes >= 2
    assert reached and clearance > 0.0


def test_the_stall_timer_fires_after_stall_time_without_progress_and_not_before() -> None:
    timer = StallTimer(1.0, 1e-3)
    dt = 0.01
    assert not timer.update(0.0, 0.5)
    fired = [k for k in range(1, 300) if timer.update(k * dt, 0.5 - 0.0005 * (k % 2))]
    assert fired[0] == 100  # exactly stall_time after the best, by the tick
    timer.restart(3.0)
    # Falling by more than the progress each tick: never a stall.
    assert not any(timer.update(3.0 + k * dt, 0.5 - 0.002 * k) for k in range(300))


def test_a_route_passes_its_waypoints_within_the_tolerance_and_ends() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    route = Route(path, np.array([0.4, 0.0]))
    assert np.max(np.abs(np.diff(route.waypoints, axis=0))) <= WAYPOINT_SPACING + 1e-12
    wp = route.advance(np.array([0.4, 0.0]))
    assert np.linalg.norm(wp - [0.4, 0.0]) >= WAYPOINT_TOLERANCE  # ahead of the arm
    assert wp[0] > 0.4 and wp[1] == 0.0  # along the path, not back to its start
    held = route.advance(np.array([0.4, 0.0]))
    assert np.array_equal(held, wp)  # no progress, no advance
    assert route.advance(np.array([1.0, 0.95])) is not None  # no skipping ahead
    for q in route.waypoints[route.index:]:  # the arm walks the route
        out = route.advance(q)
    assert out is None  # within the tolerance of the end: the route is done


def test_a_route_is_followed_to_its_last_waypoint_not_only_near_it() -> None:
    """The last waypoint is a configuration at the goal: the route ends at it."""
    path = np.array([[0.0, 0.0], [1.0, 0.0]])
    route = Route(path, np.array([0.0, 0.0]))
    end = route.waypoints[-1]
    for q in route.waypoints[:-1]:
        route.advance(q)
    near = end - np.array([0.5 * WAYPOINT_TOLERANCE, 0.0])  # a waypoint on the way: passed
    assert np.array_equal(route.advance(near), end)
    assert np.array_equal(route.advance(end - [2.0 * END_TOLERANCE, 0.0]), end)
    assert route.advance(end - [0.5 * END_TOLERANCE, 0.0]) is None


def stall_asked_at(where: list[float] | None, speed: float, leaves: float = math.inf):
    """When the fallback asks for a plan for an arm held still at its start.

    The moving circle of :func:`moving_trap` is put at ``where`` (or left where it is),
    moving at ``speed`` [m/s] along y, and taken far away at time ``leaves`` [s].
    """
    scene = scene_from_dict(moving_trap())
    fb = scene.controller().fallback
    world = scene.problem.world
    p0 = world.obstacle_positions().copy()
    try:
        fb.reset(0.0)
        for k in range(int(3.0 * RATE)):
            t = k / RATE
            p, v = p0.copy(), np.zeros_like(p0)
            p[-1] = where if where is not None and t < leaves else [5.0, 5.0]
            v[-1] = [0.0, speed]
            world.update(p, v)
            fb.target(t, scene.q0)
            fb.observe(0.8)  # the goal error never falls: no progress at all
            if fb.asked:
                return fb.asked[0]
        return None
    finally:
        fb.close()


def test_a_stall_waits_for_a_passing_obstacle_for_at_most_one_more_stall_time() -> None:
    near = [0.1, 0.5]  # 0.05 m from the upright arm: inside rho1
    assert stall_asked_at(near, 0.0) == pytest.approx(1.0)  # still: no wait
    assert stall_asked_at([5.0, 5.0], 0.5) == pytest.approx(1.0)  # moving, far: no wait
    assert stall_asked_at(near, 0.5) == pytest.approx(2.0)  # moving, near: one more
    # It leaves the arm's reach at 1.45 s: the plan is asked for at the next look.
    assert stall_asked_at(near, 0.5, leaves=1.45) == pytest.approx(1.5)


def test_a_stall_time_not_above_zero_is_one_line_naming_the_key() -> None:
    with pytest.raises(InputError, match="control.stall_time"):
        scene_from_dict(moving_trap(stall_time=0.0))
    d = moving_trap()
    d["control"]["law"] = "legacy"
    with pytest.raises(InputError, match="solver.fallback.*tracking"):
        scene_from_dict(d).controller()


def test_simulate_json_has_the_fallback_keys(tmp_path: Path, capsys) -> None:
    path = write_scene(tmp_path / "trap.toml", moving_trap("none"))
    out = tmp_path / "s.json"
    assert main(["simulate", str(path), "--duration", "0.05", "--json", str(out),
                 "--quiet"]) == 1
    s = json.loads(out.read_text())
    assert s["fallback_used"] is False and s["replans"] == 0
    assert s["global_planning_time"] is None and s["global_path_length"] is None
    capsys.readouterr()


# -- the planning thread's own problem, for every kind of scene ---------------------------

FRESH_SCENES = ("iiwa_spheres.toml", "iiwa_pose.toml", "iiwa_sweep.toml", "panda_crossing.toml",
                "planar_dynamic.toml")
"""A position goal (its config has ``goal.orientation = None``), a pose goal, spheres on a
path (the config has their ``center`` too), a ``[control]`` table, a planar scene."""


@pytest.mark.parametrize("name", FRESH_SCENES)
def test_the_planning_threads_problem_is_the_scenes_own(name: str) -> None:
    from newtonapf.scene.load import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / name)
    fresh = scene.fresh_problem()
    assert fresh is not scene.problem
    rng = np.random.default_rng(7)
    for q in (scene.q0, scene.q0 + rng.uniform(-0.2, 0.2, scene.q0.shape)):
        a, b = scene.problem.evaluate(q), fresh.evaluate(q)
        assert a.value == b.value
        np.testing.assert_array_equal(a.clearance.pairs, b.clearance.pairs)
        np.testing.assert_array_equal(a.clearance.self_pairs, b.clearance.self_pairs)
    np.testing.assert_array_equal(scene.problem.world.obstacle_positions(),
                                  fresh.world.obstacle_positions())
    np.testing.assert_array_equal(scene.problem.attraction.goal, fresh.attraction.goal)


def test_a_spatial_position_goal_gets_a_plan_from_the_background_planner() -> None:
    """The published dynamic suite's scenes: an arm, spheres, a position goal."""
    from newtonapf.planning.background import BackgroundPlanner
    from newtonapf.planning.global_plan import REASONS
    from newtonapf.planning.snapshot import WorldSnapshot
    from newtonapf.scene.load import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "iiwa_spheres.toml")
    settings = dataclasses.replace(scene.settings, fallback="ompl", global_time=5.0)
    planner = BackgroundPlanner(scene.fresh_problem, settings)
    try:
        plan = planner.submit(scene.q0, WorldSnapshot.take(scene.problem)).result(timeout=120)
    finally:
        planner.close()
    assert plan.reason in REASONS
    assert plan.found
    assert first_unsafe_segment(scene.problem, plan.path) is None
