"""The background planner: concurrent plans beside a moving world, cancel and replace.

Each plan runs in a problem of its own, in a snapshot of the world taken when it was
asked for. Here the live world is moved on the test's thread the whole time two
planners plan on theirs, and each result must be the path a serial plan in a fresh
problem with the same snapshot and seed gives, to the last bit.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from concurrent.futures import CancelledError

import numpy as np
import pytest

from newtonapf.planning.background import BackgroundPlanner
from newtonapf.planning.global_plan import plan_path
from newtonapf.planning.snapshot import WorldSnapshot
from newtonapf.scene import scene_from_dict
from test_planning_fallback import U_TRAP


def table(goal: list[float] | None = None) -> dict:
    d = copy.deepcopy(U_TRAP)
    if goal is not None:
        d["goal"]["position"] = goal
    return d


def settings(seed: int):
    return dataclasses.replace(scene_from_dict(table()).settings, seed=seed)


def test_concurrent_plans_beside_a_moving_world_equal_serial_plans() -> None:
    live = scene_from_dict(table())
    problem = live.problem
    p0 = problem.world.obstacle_positions()
    # Snapshots of two different worlds: the U shifted down 2 cm, and 2 cm left.
    problem.world.update(p0 + [0.0, -0.02])
    snap_a = WorldSnapshot.take(problem)
    problem.world.update(p0 + [-0.02, 0.0])
    problem.set_goal(np.array([-0.62, 1.08]))
    snap_b = WorldSnapshot.take(problem)
    rng = np.random.default_rng(0)
    with BackgroundPlanner(lambda: scene_from_dict(table()).problem, settings(1)) as one, \
            BackgroundPlanner(lambda: scene_from_dict(table()).problem, settings(2)) as two:
        fa = one.submit(live.q0, snap_a)
        fb = two.submit(live.q0, snap_b)
        moves = 0
        while not (fa.done() and fb.done()):
            # The live world keeps moving, and is measured, on this thread.
            problem.world.update(p0 + rng.normal(0.0, 0.05, p0.shape))
            problem.evaluate(live.q0)
            moves += 1
        a, b = fa.result(), fb.result()
    assert moves > 10
    assert a.found and b.found
    for snap, seed, got in ((snap_a, 1, a), (snap_b, 2, b)):
        fresh = scene_from_dict(table()).problem
        snap.apply(fresh)
        serial = plan_path(fresh, live.q0, settings(seed))
        assert np.array_equal(serial.path, got.path)
        assert np.array_equal(serial.raw, got.raw)
    assert not np.array_equal(a.path[-1], b.path[-1])  # two goals, two ends


def test_a_snapshot_is_a_copy_and_applies_to_a_private_problem() -> None:
    live = scene_from_dict(table())
    snap = WorldSnapshot.take(live.problem)
    before = np.array(snap.positions)
    live.problem.world.update(before + 1.0)
    live.problem.set_goal(np.array([0.1, 0.2]))
    assert np.array_equal(snap.positions, before) and np.array_equal(snap.goal, [-0.6, 1.1])
    with pytest.raises(ValueError):
        snap.positions[0, 0] = 5.0  # read-only
    private = scene_from_dict(table()).problem
    private.world.update(before - 1.0)
    snap.apply(private)
    assert np.array_equal(private.world.obstacle_positions(), before)
    assert np.array_equal(private.attraction.goal, [-0.6, 1.1])


def test_a_new_request_replaces_the_pending_and_cancels_the_running() -> None:
    live = scene_from_dict(table())
    snap = WorldSnapshot.take(live.problem)
    # A goal out of reach keeps the first plan busy.
    stuck = dataclasses.replace(settings(0), global_time=60.0)
    # blocked_goal=False: the walled-in goal keeps the plan busy until it is cancelled.
    with BackgroundPlanner(lambda: scene_from_dict(table()).problem, stuck,
                           blocked_goal=False) as planner:
        first = planner.submit(live.q0, _walled_in(live))
        while not (first.running() or first.done()):
            time.sleep(0.01)
        assert first.running()
        second = planner.submit(live.q0, snap)
        third = planner.submit(live.q0, snap)  # replaces the second before it runs
        t0 = time.perf_counter()
        result = third.result(timeout=60.0)
        assert first.cancelled() and second.cancelled() and not third.cancelled()
    assert result.found
    with pytest.raises(CancelledError):
        first.result()
    with pytest.raises(CancelledError):
        second.result()
    assert time.perf_counter() - t0 < 60.0


def test_cancel_stops_a_running_plan_and_close_stops_the_worker() -> None:
    live = scene_from_dict(table())
    planner = BackgroundPlanner(lambda: scene_from_dict(table()).problem, settings(0),
                                blocked_goal=False)
    future = planner.submit(live.q0, _walled_in(live))
    while not future.running():
        time.sleep(0.01)
    t0 = time.perf_counter()
    assert future.cancel()
    with pytest.raises(CancelledError):
        future.result(timeout=30.0)
    assert time.perf_counter() - t0 < 30.0
    planner.close()
    assert not planner._thread.is_alive()


def _walled_in(live) -> WorldSnapshot:
    """A snapshot whose goal is walled in: with ``blocked_goal=False`` the plan runs until
    its budget or a cancel.

    The trap's circles are moved onto a ring of radius 0.12 m round the goal, their
    forbidden zones overlapping: the goal is within reach and clear of every obstacle
    (so no check refuses it at once), but every configuration that reaches it crosses
    the ring.
    """
    snap = WorldSnapshot.take(live.problem)
    m = len(snap.positions)
    angle = 2.0 * np.pi * np.arange(m) / m
    ring = snap.goal + 0.12 * np.column_stack([np.cos(angle), np.sin(angle)])
    return dataclasses.replace(snap, positions=ring)


def test_by_default_a_walled_in_goal_is_given_up_at_once() -> None:
    """Every configuration at the walled-in goal collides: the plan ends, not its budget."""
    live = scene_from_dict(table())
    slow = dataclasses.replace(settings(0), global_time=60.0)
    with BackgroundPlanner(lambda: scene_from_dict(table()).problem, slow) as planner:
        t0 = time.perf_counter()
        result = planner.submit(live.q0, _walled_in(live)).result(timeout=60.0)
    assert result.reason == "no_path_found" and result.goals == 0
    assert time.perf_counter() - t0 < 30.0
