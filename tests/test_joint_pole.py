"""No step ever lands a joint on the joint-limit barrier's pole, whatever the policy.

Issue 8 found paper steps of 0.4-0.5 rad on an iiwa14 scene clamped joint 1 exactly onto
its limit, the pole of a joint-limit barrier with rho0 = 0: H was all NaN and LAPACK
raised. The pole is now a forbidden zone like rho0: the clamped end is refused and the
step halved.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from newtonapf import solve
from newtonapf.fields import JointLimitRepulsion
from newtonapf.scene import read_toml, scene_from_dict

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _scene(**solver):
    d = read_toml(SCENES / "iiwa_spheres.toml")
    d["solver"] = {**d.get("solver", {}), **solver}
    return scene_from_dict(d)


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
@pytest.mark.parametrize(("step", "length"), [("paper", 0.5), ("paper", 0.4),
                                              ("safeguarded", 3.0)])
def test_every_policy_driven_into_a_limit_stays_off_the_pole(method, step, length):
    key = "alpha" if step == "paper" else "max_step"
    scene = _scene(method=method, step=step, max_iterations=80, **{key: length})
    problem = scene.problem
    pole = next(f.barrier.rho0 for f in problem.fields if isinstance(f, JointLimitRepulsion))
    assert pole == 0.0  # the scene's default: the limit itself is the pole
    r = solve(problem, scene.q0, scene.settings)
    assert r.reason != "numerical_error"
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.potential))
    margins = np.minimum(r.q - problem.robot.lower, problem.robot.upper - r.q)
    assert margins.min() > pole
    # The steps were long enough to reach a limit: some joint came within 0.05 rad of one
    # at some iterate, or a step was cut.
    assert margins.min() < 0.05 or r.cuts.sum() > 0


@pytest.mark.parametrize("method", ["newton", "gd", "momentum"])
@pytest.mark.parametrize("step", ["paper", "safeguarded"])
def test_a_goal_beyond_a_joint_limit_pins_the_joint_short_of_its_pole(method, step):
    # Joint 1 starts 0.05 rad below its upper limit and the goal lies further round the
    # base: every descent direction pushes joint 1 into its limit, and a 0.5 rad step
    # would overshoot it. Before the pole was a forbidden zone, the clamp put joint 1
    # exactly on the barrier's pole and the run died on a NaN Hessian.
    d = read_toml(SCENES / "iiwa_spheres.toml")
    probe = scene_from_dict(d)
    robot = probe.problem.robot
    q0 = probe.q0.copy()
    q0[0] = robot.upper[0] - 0.05
    beyond = q0.copy()
    beyond[0] = robot.upper[0] + 0.6
    d["robot"]["q0"] = q0.tolist()
    d["goal"]["position"] = robot.state(beyond).p_world_ee.tolist()
    d.pop("obstacles", None)
    d["solver"] = {"method": method, "step": step, "alpha": 0.5, "max_step": 0.5,
                   "max_iterations": 60}
    scene = scene_from_dict(d)
    problem = scene.problem
    r = solve(problem, scene.q0, scene.settings)
    assert r.reason != "numerical_error", r.reason
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.potential))
    assert np.all(r.q[:, 0] < robot.upper[0])
    if step == "paper":
        # The fixed step overshoots the limit: the clamped end, on the pole, was refused
        # and the step halved (the old rule accepted it and ended in numerical_error).
        assert r.cuts.sum() > 0
