"""The safeguarded line search's memory of the step length (issue 17 item 4).

Gradient descent and momentum have no natural step length: their trial step is ``-g``
scaled to a peak of ``max_step``, which usually needs many halvings. The search starts
one doubling above the halving it accepted last, and falls back on the larger steps it
skipped before it refuses a step. Checks are counted on the result (``checks``), never
timed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from newtonapf import Problem, SolverSettings, solve
from newtonapf.fields import Barrier, ObstacleRepulsion, PositionAttraction
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import read_toml, scene_from_dict
from newtonapf.solver.directions import GradientDirection, NewtonDirection
from newtonapf.solver.newton import Damping
from newtonapf.solver.policies import SafeguardedStep

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "paper_test2.toml"


@pytest.fixture(scope="module")
def test2():
    return scene_from_dict(read_toml(SCENE), source=str(SCENE))


@pytest.fixture(scope="module")
def gd_run(test2):
    return solve(test2.problem, test2.q0, test2.with_overrides(method="gd").settings)


def test_gd_on_test2_reaches_the_goal_with_at_most_three_checks_a_step(gd_run):
    assert gd_run.reason == "goal"
    # Without the memory every step tries halvings 0, 1, ... k: a median of 8 checks.
    assert np.median(gd_run.checks[1:]) <= 3
    assert gd_run.checks[0] == 0 and np.all(gd_run.checks[1:] >= 1)


def test_gd_search_starts_one_doubling_above_the_last_accepted_halving(gd_run):
    cuts, checks = gd_run.cuts[1:], gd_run.checks[1:]
    start = np.maximum(np.concatenate([[0], cuts[:-1]]) - 1, 0)
    # The first step is tried from the full step; each later one from k - 1, so its
    # accepted halving is never more than one doubling above the last.
    assert np.all(cuts >= start)
    assert checks[0] == cuts[0] + 1
    # Found going down from the start: checks = cut - start + 1 (no fallback needed).
    assert np.array_equal(checks, cuts - start + 1)
    assert np.any(cuts > start) and np.any(cuts == start)  # it shrinks and it grows


def test_newton_tries_the_full_step_first(test2):
    r = solve(test2.problem, test2.q0, test2.settings)
    assert r.reason == "goal"
    assert np.array_equal(r.checks[1:], r.cuts[1:] + 1)


class _Uphill(GradientDirection):
    """Gradient ascent: no halving lowers u, so every step is refused."""

    def _raw(self, model):
        return model.g, 0.0


def _small_problem() -> tuple[Problem, np.ndarray]:
    robot = PlanarChain(0.2, n_links=5)
    world = World(robot, [Spheres(np.array([[0.05, 0.45]]), np.array([0.0]))],
                  self_collision=False)
    rep = ObstacleRepulsion(Barrier(0.02, 0.2, 2e-3, "paper_c1", "field"))
    problem = Problem(robot, world, PositionAttraction(np.array([0.35, 0.55])), [rep],
                      rho0=0.02)
    return problem, np.array([1.2, 0.3, -0.2, 0.4, 0.1])


def test_a_step_is_refused_only_after_every_halving_including_those_skipped():
    problem, q0 = _small_problem()
    ev = problem.evaluate(q0)
    model = problem.model(ev, hessian=False)
    policy = SafeguardedStep(0.2, max_cuts=12)
    policy.level = 8  # the memory starts the search at halving 7
    out = policy.step(problem, ev, model, _Uphill())
    assert not out.accepted
    assert out.checks == 13  # halvings 7..12, then the skipped 0..6
    assert policy.level == 0  # the next step starts from the full step again


def test_the_memory_starts_gd_at_k_minus_one_and_newton_at_the_full_step():
    # Newton's full step is accepted here, whatever the memory says. Gradient descent
    # from a memory of 40 starts at halving 39, which (a tiny step) lowers u.
    problem, q0 = _small_problem()
    ev = problem.evaluate(q0)
    model = problem.model(ev)
    direction = NewtonDirection(Damping(lambda_max=0.0))
    policy = SafeguardedStep(0.2)
    policy.level = 40
    full = policy.step(problem, ev, model, direction)
    assert full.accepted and full.cuts == 0 and full.checks == 1  # natural length
    gd = GradientDirection()
    policy.level = 40
    out = policy.step(problem, ev, problem.model(ev, hessian=False), gd)
    assert out.accepted and out.cuts == 39 and out.checks == 1
    assert out.end.value < ev.value


def test_momentum_at_beta_zero_is_still_gradient_descent(test2):
    settings = SolverSettings(method="momentum", beta=0.0, max_iterations=60,
                              tolerance=test2.settings.tolerance)
    mom = solve(test2.problem, test2.q0, settings)
    gd = solve(test2.problem, test2.q0, SolverSettings(method="gd", max_iterations=60,
                                                       tolerance=test2.settings.tolerance))
    np.testing.assert_allclose(mom.q, gd.q, atol=1e-12)
    np.testing.assert_array_equal(mom.checks, gd.checks)
