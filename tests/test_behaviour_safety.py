"""Hard limits, seen through the public API: joint limits, self_rho0, swept paths.

- With the joint-limit field off, the hard clamp alone holds a joint at its limit only
  while its descent points outward: when it points inward the joint leaves the limit.
- ``field.self_collision.rho0`` is a hard threshold: a self pair closer than it is
  unsafe (infinite potential), and a step ending there is rejected.
- A link sweeping through a non-adjacent link in one step is rejected although both
  ends of the step are clear.

Geometry is checked with this file's own kinematics (conftest's plain FK loop), not the
library's.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import fk_joints, point_segment_distance
from newtonapf import CollisionAtStartError, Problem, SolverSettings, solve
from newtonapf.fields import PositionAttraction
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import load_scene
from newtonapf.solver.safety import step_is_safe

# --------------------------------------------------------------------------------------
# Leaving a joint limit under the hard clamp alone.
# --------------------------------------------------------------------------------------

LIMIT = 0.8
"""Joint 1's limits are +-LIMIT [rad]; joint 2's are +-2.5."""


def two_link(goal_q: np.ndarray) -> tuple[PlanarChain, Problem]:
    """2 links of 0.5 m with limits, a goal at fk(goal_q), and no joint-limit field.

    With two links the goal fixes joint 1 (up to the elbow's mirror image, which needs
    it at ``goal_q[0] + goal_q[1]``): the joint cannot stay at its limit and reach it.
    """
    robot = PlanarChain(0.5, 2, lower=[-LIMIT, -2.5], upper=[LIMIT, 2.5])
    goal = fk_joints(robot.link_lengths, robot.base, goal_q)[-1]
    return robot, Problem(robot, World(robot, [], self_collision=False),
                          PositionAttraction(goal), [], rho0=0.0)


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
@pytest.mark.parametrize("step", ["safeguarded", "paper"])
@pytest.mark.parametrize("side", [1.0, -1.0], ids=["upper", "lower"])
def test_a_joint_at_its_limit_leaves_it_when_descent_points_inward(side, step, method):
    # Start with joint 1 exactly at its limit; the goal needs it at side * (-0.2) (or at
    # side * 0.4 for the mirrored elbow): well inside, so descent points inward.
    robot, problem = two_link(side * np.array([-0.2, 0.6]))
    q0 = side * np.array([LIMIT, 0.6])
    g = problem.model(problem.evaluate(q0), hessian=False).g
    assert side * g[0] > 0  # -g points into the range of joint 1
    settings = SolverSettings(method=method, step=step, alpha=0.02, tolerance=0.01,
                              max_iterations=600)
    r = solve(problem, q0, settings)
    assert np.all(np.abs(r.q[:, 0]) <= LIMIT)
    # It leaves at the first step and never comes back to the limit.
    assert side * r.q[1, 0] < LIMIT - 1e-4, r.q[1]
    assert np.all(side * r.q[1:, 0] < LIMIT - 1e-4)
    assert side * r.q[-1, 0] < 0.5
    # Safeguarded Newton and gd reach the goal (a fixed step may never land within the
    # tolerance; safeguarded momentum stalls for its own reason, see
    # test_behaviour_methods).
    if step == "safeguarded" and method != "momentum":
        assert r.converged, (r.reason, r.final_error)


@pytest.mark.parametrize("step", ["safeguarded", "paper"])
@pytest.mark.parametrize("side", [1.0, -1.0], ids=["upper", "lower"])
def test_a_joint_at_its_limit_stays_there_when_descent_points_outward(side, step):
    # The mirror case: the goal lies beyond the limit, so descent presses the joint out;
    # the clamp holds it exactly at the limit while joint 2 still moves.
    robot, problem = two_link(side * np.array([1.3, 0.2]))
    q0 = side * np.array([LIMIT, 1.0])
    g = problem.model(problem.evaluate(q0), hessian=False).g
    assert side * g[0] < 0
    r = solve(problem, q0, SolverSettings(step=step, alpha=0.02, max_iterations=100))
    np.testing.assert_array_equal(r.q[:, 0], side * LIMIT)
    assert abs(r.q[-1, 1] - r.q[0, 1]) > 0.02


# --------------------------------------------------------------------------------------
# self_collision.rho0 as a hard threshold.
# --------------------------------------------------------------------------------------

U_LENGTHS = np.array([0.3, 0.1, 0.3])
"""A U-shaped 3-link chain: link 3 folds back over link 1, 0.1 m above it."""


def u_config(gap: float) -> np.ndarray:
    """(3,) configuration whose links 1 and 3 are ``gap`` [m] apart.

    At ``q = (0, pi/2, pi/2 + phi)`` link 3 runs from (0.3, 0.1) to
    ``(0.3 (1 - cos phi), 0.1 - 0.3 sin phi)``: its tip is the closest point to link 1.
    """
    phi = np.arcsin((0.1 - gap) / 0.3)
    return np.array([0.0, np.pi / 2, np.pi / 2 + phi])


def self_gap(q: np.ndarray) -> float:
    """Distance between links 1 and 3 by this file's own kinematics [m]."""
    j = fk_joints(U_LENGTHS, np.zeros(2), q)
    ends = np.array([j[2], j[3]])
    return float(point_segment_distance(j[0][None], j[1][None], ends).min())


SCENE = """
name = "U-shaped chain"

[robot]
type = "planar"
links = 3
link_length = [0.3, 0.1, 0.3]
q0 = [0.0, 1.5707963267948966, 1.5707963267948966]

[goal]
position = [0.1, 0.3]

[field.self_collision]
rho0 = {rho0}
rho1 = 0.09
"""


def u_scene(tmp_path, rho0: float):
    """The U chain loaded from a scene file with ``field.self_collision.rho0 = rho0``."""
    path = tmp_path / "u.toml"
    path.write_text(SCENE.format(rho0=rho0))
    return load_scene(path)


@pytest.mark.parametrize("gap", [0.049, 0.03, 0.001])
def test_a_self_pair_closer_than_self_rho0_is_unsafe(tmp_path, gap):
    scene = u_scene(tmp_path, 0.05)
    q = u_config(gap)
    assert self_gap(q) == pytest.approx(gap, abs=1e-12)
    ev = scene.problem.evaluate(q)
    assert ev.clearance.safe is False
    assert ev.value == np.inf
    with pytest.raises(CollisionAtStartError):
        solve(scene.problem, q)


@pytest.mark.parametrize("gap", [0.051, 0.08])
def test_a_self_pair_beyond_self_rho0_is_safe(tmp_path, gap):
    # The threshold is rho0 itself: just outside it is safe and finite.
    scene = u_scene(tmp_path, 0.05)
    ev = scene.problem.evaluate(u_config(gap))
    assert ev.clearance.safe is True
    assert np.isfinite(ev.value)


def test_the_threshold_moves_with_self_rho0(tmp_path):
    # The same 3 cm gap is unsafe with rho0 = 5 cm and safe with the default 1 cm.
    q = u_config(0.03)
    assert u_scene(tmp_path, 0.05).problem.evaluate(q).clearance.safe is False
    assert u_scene(tmp_path, 0.01).problem.evaluate(q).clearance.safe is True


def test_self_rho0_is_hard_without_a_self_collision_field():
    # The threshold is the problem's, not the repulsion field's: no field at all here.
    robot = PlanarChain(U_LENGTHS)
    problem = Problem(robot, World(robot, []), PositionAttraction(np.array([0.1, 0.3])), [],
                      rho0=0.0, self_rho0=0.05)
    assert problem.evaluate(u_config(0.03)).clearance.safe is False
    assert problem.evaluate(u_config(0.03)).value == np.inf
    assert problem.evaluate(u_config(0.07)).clearance.safe is True


def test_step_check_rejects_a_step_ending_within_self_rho0(tmp_path):
    scene = u_scene(tmp_path, 0.05)
    problem = scene.problem
    start = problem.evaluate(u_config(0.1))
    assert start.clearance.safe
    # Ends 3 cm apart (inside rho0 = 5 cm, without the links touching): rejected.
    ok, end, _ = step_is_safe(problem, start, u_config(0.03) - u_config(0.1))
    assert not ok and end is None
    # Ends 7 cm apart: accepted, so the rejection above is the threshold's.
    ok, end, _ = step_is_safe(problem, start, u_config(0.07) - u_config(0.1))
    assert ok and end.clearance.safe


# --------------------------------------------------------------------------------------
# A link swept through a non-adjacent link in one step.
# --------------------------------------------------------------------------------------

SWEEP_LENGTHS = np.array([1.0, 0.2, 0.6])
"""Link 1 along +x; links 2 and 3 fold back over it, 0.2 m above."""

SWEEP_Q = np.array([0.0, np.pi / 2, np.pi / 2])
"""(3,) start: link 3 from (1, 0.2) to (0.4, 0.2) [rad]."""


def sweep_problem(self_collision: bool = True) -> Problem:
    """The folded chain with self-collision and nothing else in the world."""
    robot = PlanarChain(SWEEP_LENGTHS)
    return Problem(robot, World(robot, [], self_collision=self_collision),
                   PositionAttraction(np.array([0.5, 0.5])), [], rho0=0.0, self_rho0=0.01)


def gap_13(qs: np.ndarray) -> np.ndarray:
    """(T,) distance between links 1 and 3 along configurations, by sampling link 3."""
    out = []
    for q in qs:
        j = fk_joints(SWEEP_LENGTHS, np.zeros(2), q)
        pts = j[2] + np.linspace(0, 1, 401)[:, None] * (j[3] - j[2])
        out.append(point_segment_distance(j[0][None], j[1][None], pts).min())
    return np.array(out)


def test_a_link_swept_through_another_in_one_step_is_rejected():
    # Turning joint 2 by +2.5 rad swings links 2 and 3 about (1, 0), rigidly: link 3 passes
    # through link 1 and ends below it, clear again.
    problem = sweep_problem()
    dq = np.array([0.0, 2.5, 0.0])
    ts = np.linspace(0.0, 1.0, 201)
    gaps = gap_13(SWEEP_Q[None] + ts[:, None] * dq[None])
    assert gaps[0] > 0.15 and gaps[-1] > 0.15  # both ends well clear
    assert gaps.min() < 1e-3  # the path goes through link 1
    start = problem.evaluate(SWEEP_Q)
    end = problem.evaluate(SWEEP_Q + dq)
    assert start.clearance.safe and end.clearance.safe
    ok, end_ev, _ = step_is_safe(problem, start, dq)
    assert not ok and end_ev is None


def test_the_same_sweep_is_accepted_away_from_the_link_or_without_self_collision():
    # Controls: turning the other way keeps link 3 clear; and without self pairs the
    # sweep through link 1 is no collision at all.
    problem = sweep_problem()
    start = problem.evaluate(SWEEP_Q)
    away = np.array([0.0, -0.5, 0.0])
    assert gap_13(SWEEP_Q[None] + np.linspace(0, 1, 51)[:, None] * away).min() > 0.15
    assert step_is_safe(problem, start, away)[0]
    free = sweep_problem(self_collision=False)
    assert step_is_safe(free, free.evaluate(SWEEP_Q), np.array([0.0, 2.5, 0.0]))[0]
