"""A planned path played back among moving obstacles (the dynamic family's planner)."""

from __future__ import annotations

import numpy as np

from conftest import fk_joints
from newtonapf.bench.open_loop import path_times, play
from newtonapf.scene.build import scene_from_dict


def _scene(velocity: list[float], center: tuple[float, float] = (0.9, 0.3)) -> object:
    return scene_from_dict({
        "robot": {"type": "planar", "links": 3, "link_length": 0.3, "q0": [1.2, 0.0, 0.0]},
        "goal": {"position": [0.6, 0.3], "tolerance": 0.02},
        "field": {"rho0": 0.03, "rho1": 0.1},
        "obstacles": [{"type": "circle", "center": list(center), "radius": 0.02,
                       "velocity": velocity}],
        "control": {"rate": 50.0, "duration": 5.0, "max_joint_velocity": 0.5},
    })


def _brute_clearance(q: np.ndarray, center: np.ndarray) -> float:
    """rho - rho0 of the obstacle (radius 0.02) to the arm, sampled densely along it."""
    p = fk_joints(np.full(3, 0.3), np.zeros(2), q)
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    pts = np.concatenate([p[i] + s * (p[i + 1] - p[i]) for i in range(3)])
    return float(np.min(np.linalg.norm(pts - center, axis=1))) - 0.02 - 0.03


def test_path_times_run_each_segment_at_the_slowest_joints_limit() -> None:
    q = np.array([[0.0, 0.0], [0.5, 0.1], [0.5, 0.5]])
    t = path_times(q, np.array([1.0, 0.5]))
    assert np.allclose(t, [0.0, 0.5, 1.3])  # max(0.5/1, 0.1/0.5); then 0.4/0.5


def test_an_obstacle_that_walks_into_the_path_is_counted_at_every_sample() -> None:
    # The arm swings down from 1.2 rad towards 0.3 rad; the point walks left into it.
    q = np.linspace([1.2, 0.0, 0.0], [0.3, 0.0, 0.0], 50)
    moving = _scene([-0.3, 0.0])
    p = play(moving, q, converged=True)
    times = path_times(q, np.full(3, 0.5))
    assert p.duration == times[-1] and p.ticks == int(np.floor(times[-1] * 50 + 1e-9)) + 1
    expected = []
    for k in range(p.ticks):
        t = k / 50
        qt = np.array([np.interp(t, times, q[:, j]) for j in range(3)])
        expected.append(_brute_clearance(qt, np.array([0.9 - 0.3 * t, 0.3])))
    expected = np.array(expected)
    assert (expected <= 0).sum() > 0, "the scene must make the path collide"
    assert p.violations == int((expected <= 0).sum())
    assert abs(p.min_clearance - expected.min()) < 1e-4
    assert not (p.reached and p.violations == 0)
    # The world is put back at t = 0 afterwards.
    assert np.allclose(moving.problem.world.obstacle_positions()[0], [0.9, 0.3])


def test_a_path_among_still_obstacles_has_no_violation_and_reaches() -> None:
    q = np.linspace([1.2, 0.0, 0.0], [0.3, 0.0, 0.0], 50)
    p = play(_scene([0.0, 0.0], (0.3, -0.4)), q, converged=True)
    assert p.violations == 0 and p.reached and p.min_clearance > 0
    # A path longer than the duration does not reach, even when the plan converged.
    slow = np.linspace([1.2, 0.0, 0.0], [-1.8, 0.0, 0.0], 50)  # 3 rad at 0.5 rad/s = 6 s
    assert not play(_scene([0.0, 0.0], (0.3, -0.4)), slow, converged=True).reached
