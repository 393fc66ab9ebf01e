"""The fused planning iteration equals the Python iteration, step for step.

With the compiled kernels, a safeguarded or paper-policy step runs as one kernel call
(:mod:`newtonapf.solver.compiled_step`); with ``compiled_step.ENABLED`` off, the same
step runs from Python (model, direction, policy, continuous check), on the same
kernels. Both must take the same steps: the same iterates to the last bit, the same
halvings, checks, damping and stop reason, for every method, on planar and spatial
problems, with the memories (Newton's boost, momentum's velocity, the halving accepted
last), joints blocked at a limit and refused steps all exercised.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import build_problem, random_cluttered_scene
from newtonapf.kernels import backend_name
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import load_scene
from newtonapf.solver import compiled_step
from newtonapf.solver.run import SolverSettings, make_stepper, solve

pytestmark = pytest.mark.skipif(backend_name() == "numpy",
                                reason="the fused iteration needs the compiled kernels")

METHODS = ("newton", "gd", "momentum")
STEPS = ("safeguarded", "paper")
SERIES = ("q", "potential", "step_norm", "damping", "cuts", "checks", "clearance_links",
          "clearance_self", "joint_margin")


def _both(problem, q0, settings, monkeypatch):
    """The run with the fused iteration and the run without it."""
    runs = []
    for fused in (True, False):
        monkeypatch.setattr(compiled_step, "ENABLED", fused)
        runs.append(solve(problem, q0, settings, check_goal=False))
    return runs


def _assert_same(a, b):
    assert (a.reason, a.iterations, a.safety_cuts) == (b.reason, b.iterations, b.safety_cuts)
    for name in SERIES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", range(4))
def test_planar_clutter_runs_are_identical(method, seed, step, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    scene = random_cluttered_scene(rng)
    settings = SolverSettings(method=method, step=step, max_iterations=150)
    a, b = _both(scene.problem, scene.q0, settings, monkeypatch)
    _assert_same(a, b)


def _clamped_chain():
    """A chain whose joints reach their limits on the way: no limit field, hard clamp."""
    chain = PlanarChain(0.2, 6, lower=np.full(6, -0.35), upper=np.full(6, 0.35))
    q0 = np.full(6, 0.1)
    scene = build_problem(chain, np.array([[0.6, 0.45]]), 0.05, np.array([0.3, 0.9]), q0,
                          self_collision=False)
    return scene.problem, q0


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("method", METHODS)
def test_runs_with_joints_blocked_at_their_limits_are_identical(method, step, monkeypatch):
    problem, q0 = _clamped_chain()
    settings = SolverSettings(method=method, step=step, max_iterations=120)
    a, b = _both(problem, q0, settings, monkeypatch)
    _assert_same(a, b)
    # The run did press joints against their limits and went on from there.
    at_limit = np.isclose(np.abs(a.q[1:]), 0.35, rtol=0, atol=1e-12).any(axis=1)
    assert at_limit.any() and np.argmax(at_limit) + 1 < a.iterations


SPATIAL = ("iiwa_spheres", "iiwa_pose", "panda_shelf")


@pytest.mark.parametrize("step", STEPS)
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", SPATIAL)
def test_spatial_scene_runs_are_identical(name, method, step, monkeypatch):
    from importlib.resources import files

    scene = load_scene(files("newtonapf.scenes") / f"{name}.toml")
    settings = replace(scene.settings, method=method, step=step, damping=None,
                       max_iterations=120)
    a, b = _both(scene.problem, scene.q0, settings, monkeypatch)
    _assert_same(a, b)


def test_the_runs_exercise_halvings_memories_and_refusals(monkeypatch):
    """The equivalence above means something: the branches it compares are taken."""
    monkeypatch.setattr(compiled_step, "ENABLED", True)
    safety, halved, gd_levels, refused = 0, 0, set(), 0
    for seed in range(4):
        scene = random_cluttered_scene(np.random.default_rng(100 + seed))
        for method in METHODS:
            r = solve(scene.problem, scene.q0,
                      SolverSettings(method=method, max_iterations=150), check_goal=False)
            safety += r.safety_cuts
            halved += int((r.cuts > 0).sum())
            refused += r.reason == "stagnation" and r.iterations < 150
            if method == "gd":
                gd_levels |= set(r.cuts[1:].tolist())
    assert safety > 0 and halved > 0
    assert len(gd_levels) >= 3  # the memory moved the first halving tried


def test_a_fused_iteration_is_one_kernel_call_and_no_python_model(monkeypatch):
    rng = np.random.default_rng(7)
    scene = random_cluttered_scene(rng)
    problem = scene.problem
    kernel = problem._kernel
    calls = {"iterate": 0, "model": 0}
    iterate, model = kernel.iterate, kernel.model

    def counted_iterate(*a):
        calls["iterate"] += 1
        return iterate(*a)

    def counted_model(*a):
        calls["model"] += 1
        return model(*a)

    monkeypatch.setattr(kernel, "iterate", counted_iterate)
    monkeypatch.setattr(kernel, "model", counted_model)
    r = solve(problem, scene.q0, SolverSettings(max_iterations=40), check_goal=False)
    refused = r.reason in ("stagnation", "blocked", "settled")
    assert calls["iterate"] == r.iterations + refused
    assert calls["model"] == 0


@pytest.mark.parametrize("method", ("newton", "gd"))
def test_the_outcomes_model_is_the_model_at_the_start(method):
    rng = np.random.default_rng(3)
    scene = random_cluttered_scene(rng)
    problem = scene.problem
    stepper = make_stepper(problem, SolverSettings(method=method))
    ev = problem.evaluate(scene.q0)
    out = stepper.step(ev)
    ref = problem.model(ev, hessian=method == "newton")
    np.testing.assert_array_equal(out.model.g, ref.g)
    assert out.model.value == ref.value and out.model.scale == ref.scale
    # B, D B and H, computed when asked for.
    np.testing.assert_array_equal(out.model.rows, ref.rows)
    np.testing.assert_array_equal(out.model.drows, ref.drows)
    if method == "newton":
        np.testing.assert_array_equal(out.model.hessian, ref.hessian)


def test_the_paper_damping_rule_keeps_the_python_iteration(monkeypatch):
    """Newton's spectral damping under the safeguarded policy is not fused."""
    from newtonapf.solver.newton import Damping

    rng = np.random.default_rng(5)
    scene = random_cluttered_scene(rng)
    kernel = scene.problem._kernel
    calls = []
    iterate = kernel.iterate
    monkeypatch.setattr(kernel, "iterate", lambda *a: calls.append(1) or iterate(*a))
    solve(scene.problem, scene.q0,
          SolverSettings(damping=Damping(lambda_max=0.2), max_iterations=5), check_goal=False)
    assert not calls


def _free_chains():
    """Short chains without obstacles, run on past the goal: momentum overshoots there."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        n = int(rng.integers(2, 6))
        chain = PlanarChain(0.25, n)
        q0 = rng.uniform(-1, 1, n)
        goal = rng.uniform(-0.5, 0.5, 2)
        if n == 2:
            yield build_problem(chain, np.array([[5.0, 5.0]]), 0.05, goal, q0,
                                self_collision=False).problem, q0


def test_momentums_retry_without_its_memory_is_the_same(monkeypatch):
    """Where every halving of ``beta v + s`` goes uphill, both drop v and try again."""
    from newtonapf.solver.directions import MomentumDirection

    retries = []
    failed = MomentumDirection.failed

    def counted(self):
        had = failed(self)
        retries.append(had)
        return had

    monkeypatch.setattr(MomentumDirection, "failed", counted)
    settings = SolverSettings(method="momentum", max_iterations=300, stop_at_goal=False)
    for problem, q0 in _free_chains():
        a, b = _both(problem, q0, settings, monkeypatch)
        _assert_same(a, b)
    assert sum(retries) >= 2  # the Python run (the second) did retry, more than once


def test_the_paper_policy_declines_above_32_free_joints(monkeypatch):
    """Its spectral rule is NumPy's there: the kernel declines, the Python step decides."""
    chain = PlanarChain(0.03, 40)
    q0 = np.full(40, 0.05)
    problem = build_problem(chain, np.array([[3.0, 3.0]]), 0.05, np.array([0.4, 0.9]), q0,
                            self_collision=False).problem
    kernel = problem._kernel
    answers = []
    iterate = kernel.iterate

    def counted(*a):
        out = iterate(*a)
        answers.append(out[0])
        return out

    monkeypatch.setattr(kernel, "iterate", counted)
    settings = SolverSettings(step="paper", max_iterations=20)
    a, b = _both(problem, q0, settings, monkeypatch)
    _assert_same(a, b)
    from newtonapf.kernels.iteration import DECLINED

    assert answers and set(answers) == {DECLINED} and a.iterations > 0
