"""What the global planner may use: valid configurations and motions proved clear.

A motion is valid only when the continuous step check proves the whole straight
segment clear; clear ends (and a clear midpoint) are not enough.
"""

from __future__ import annotations

import numpy as np

from newtonapf.planning.path import densify, first_unsafe_segment, path_length
from newtonapf.planning.validity import ConfigurationChecker
from newtonapf.scene import scene_from_dict

# A straight two-link arm (1 m) beside a point obstacle on the x axis, 0.7 m out: at
# angle theta its distance to the arm is 0.7 |sin theta|, inside rho0 = 0.03 m for
# |theta| < 0.043 rad.
ARM = {
    "robot": {"type": "planar", "links": 2, "link_length": 0.5, "q0": [-0.1, 0.0],
              "lower": -3.0, "upper": 3.0},
    "goal": {"position": [0.0, 0.9]},
    "obstacles": [{"type": "circle", "center": [0.7, 0.0], "radius": 0.0}],
    "field": {"joint_limits": {"rho0": 0.05}},
}


def checker() -> ConfigurationChecker:
    return ConfigurationChecker(scene_from_dict(ARM).problem)


def test_a_motion_through_the_obstacle_is_refused_though_its_ends_and_middle_are_clear() -> None:
    c = checker()
    a, b = np.array([-0.1, 0.0]), np.array([0.5, 0.0])
    assert c.is_valid(a) and c.is_valid(b) and c.is_valid(0.5 * (a + b))
    assert not c.motion_is_valid(a, b)
    assert not c.motion_is_valid(b, a)


def test_a_clear_motion_is_accepted_and_counted() -> None:
    c = checker()
    assert c.motion_is_valid(np.array([0.1, 0.0]), np.array([0.6, 0.3]))
    assert c.motions == 1


def test_validity_is_the_clearance_of_obstacles_self_pairs_and_joint_poles() -> None:
    c = checker()
    assert c.is_valid(np.array([0.1, 0.0]))
    assert not c.is_valid(np.array([0.02, 0.0]))  # 0.014 m from the point: inside rho0
    assert not c.is_valid(np.array([1.0, 2.97]))  # 0.03 rad from the limit: in its pole
    assert not c.is_valid(np.array([1.0, 3.05]))  # past the limit
    folded = scene_from_dict({
        "robot": {"type": "planar", "links": 3, "link_length": 0.5},
        "goal": {"position": [0.0, 1.0]},
    }).problem
    # The third link folded back onto the first (both 0.5 m, the joints 180 deg).
    assert not ConfigurationChecker(folded).is_valid(np.array([0.0, np.pi - 1e-3, np.pi - 1e-3]))


def test_densify_keeps_the_path_and_caps_each_joint_move() -> None:
    path = np.array([[0.0, 0.0], [1.0, -0.3], [1.0, -0.3], [0.2, 0.5]])
    dense = densify(path, 0.15)
    assert np.max(np.abs(np.diff(dense, axis=0))) <= 0.15 + 1e-12
    assert all(any(np.array_equal(p, r) for r in dense) for p in path)
    assert np.isclose(path_length(dense), path_length(path))


def test_first_unsafe_segment_names_the_segment_that_crosses() -> None:
    problem = scene_from_dict(ARM).problem
    path = np.array([[-0.1, 0.0], [-0.4, 0.0], [-0.4, 0.5], [0.5, 0.5], [0.5, 0.0]])
    assert first_unsafe_segment(problem, path[:3]) is None
    # [-0.4, 0.5] -> [0.5, 0.5]: the arm, bent 0.5 rad, sweeps over the point.
    assert first_unsafe_segment(problem, path) == 2
    assert first_unsafe_segment(problem, np.array([[0.02, 0.0], [0.5, 0.0]])) == -1


def test_the_budget_is_cpu_time_of_the_planning_thread() -> None:
    import time

    from newtonapf.planning.budget import Budget

    budget = Budget(0.05)
    time.sleep(0.2)  # waiting (for the GIL, for a busy machine) costs it nothing
    assert not budget.spent() and budget.remaining() > 0.0
    end = time.monotonic() + 30.0
    x = 0
    while not budget.spent() and time.monotonic() < end:  # computing does
        x += 1
    assert budget.spent()
