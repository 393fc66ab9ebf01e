"""The paper policy's damped-least-squares step, compiled, against the NumPy reference.

:func:`newtonapf.kernels.dls.dls_step` (issue 17 item 3) must give the step, lambda and
the spectrum's ends of :func:`newtonapf.solver.newton.newton_step`'s NumPy path to
1e-10, on the models a run meets: the stretched start of Test 2 (where the DLS term is
on), seeded random configurations near the obstacles, a model restricted to free
joints, the curvature term, an extra damping, and a spatial arm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from newtonapf import solve
from newtonapf.scene import load_scene, read_toml, scene_from_dict
from newtonapf.solver import newton
from newtonapf.solver.newton import Damping, newton_step
from newtonapf.solver.run import default_damping

SCENES = Path(__file__).resolve().parents[1] / "scenes"
PAPER = default_damping("paper")


def _models(scene, n: int, seed: int, spread: float):
    """The start's model and those at ``n`` seeded, collision-free perturbations."""
    problem = scene.problem
    rng = np.random.default_rng(seed)
    out = [problem.model(problem.evaluate(scene.q0))]
    while len(out) < n + 1:
        q = scene.q0 + rng.uniform(-spread, spread, problem.nq)
        if problem.robot.has_limits:
            q = np.clip(q, problem.robot.lower, problem.robot.upper)
        ev = problem.evaluate(q)
        if ev.clearance.safe:
            out.append(problem.model(ev))
    return out


def _agree(model, damping: Damping, extra: float = 0.0) -> float:
    """Assert the two backends agree; return the DLS term's share of lambda."""
    fast = newton_step(model, damping, extra, backend="numba")
    ref = newton_step(model, damping, extra, backend="numpy")
    assert np.all(np.isfinite(fast.dq))
    scale = max(1.0, float(np.max(np.abs(ref.dq))))
    np.testing.assert_allclose(fast.dq, ref.dq, rtol=0, atol=1e-10 * scale)
    assert fast.damping == pytest.approx(ref.damping, rel=1e-10, abs=1e-14)
    assert fast.mu_min == pytest.approx(ref.mu_min, rel=1e-10, abs=1e-12)
    assert fast.mu_max == pytest.approx(ref.mu_max, rel=1e-10, abs=1e-12)
    definite = damping.floor * model.scale + damping.shift * max(0.0, -ref.mu_min) + extra
    return (ref.damping - definite) / model.scale


@pytest.fixture(scope="module")
def test2():
    path = SCENES / "paper_test2.toml"
    return scene_from_dict(read_toml(path), source=str(path))


def test_test2_models_agree_and_the_dls_term_is_exercised(test2):
    models = _models(test2, 12, seed=3, spread=0.4)
    shares = [_agree(m, PAPER) for m in models]
    assert shares[0] > 0.05  # the stretched start: sigma_min << eps, the DLS term is on
    assert min(shares) == 0.0 or any(s < shares[0] for s in shares)


def test_extra_damping_and_other_gains_agree(test2):
    for m in _models(test2, 4, seed=5, spread=0.3):
        _agree(m, Damping(shift=3.0, epsilon=0.3, lambda_max=0.5, floor=1e-6), extra=0.01)


def test_a_model_restricted_to_free_joints_agrees(test2):
    rng = np.random.default_rng(7)
    for m in _models(test2, 4, seed=9, spread=0.3):
        free = rng.random(m.g.shape[0]) > 0.3
        _agree(m.restricted(free), PAPER)


def test_the_curvature_term_agrees(test2):
    data = read_toml(SCENES / "paper_test2.toml")
    data.setdefault("field", {})["hessian"] = "full"
    scene = scene_from_dict(data, source="full_hessian")
    models = _models(scene, 6, seed=11, spread=0.4)
    assert all(m.curvature is not None for m in models)
    for m in models:
        _agree(m, PAPER)


def test_a_spatial_arm_agrees():
    scene = load_scene(SCENES / "iiwa_spheres.toml")
    for m in _models(scene, 8, seed=13, spread=0.3):
        _agree(m, PAPER)


def test_paper_step_runs_agree_on_both_backends(test2):
    # The whole run through the compiled direction against the same run through the
    # NumPy direction (distances compiled in both): the same iterates.
    settings = test2.with_overrides(step="paper").settings
    fast = solve(test2.problem, test2.q0, settings)
    original = newton._compiled_dls
    newton._compiled_dls = lambda *a: None  # every step through the NumPy path
    try:
        ref = solve(test2.problem, test2.q0, settings)
    finally:
        newton._compiled_dls = original
    assert (fast.reason, fast.iterations) == (ref.reason, ref.iterations)
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-9)
