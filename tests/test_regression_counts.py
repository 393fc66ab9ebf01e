"""Pinned iteration counts of paper Test 2 (``scenes/paper_test2.toml``).

PINNED ON PURPOSE. These numbers are the one place in the suite where the expected
value comes from the code under test: they were computed by running it, on 2026-12-15,
at commits 4e2e207 and 61c52d7 (the step-interface refactor, which left every count
alone; so did the compiled numba path on top of it, on either backend). They do not say
the counts are right; they say the counts have not changed.

A fixed-step count is chaotic in the parameters (it is the first iterate that happens
to land within the tolerance), so almost any change to the directions, the damping, the
fields, the distances or the step policies moves it. When a change moves one of these
numbers, update it deliberately, in the same commit as the algorithm change, and say in
the commit message which number moved, from what to what, and why. A change meant to be
a pure refactor or a speed-up must leave all of them alone.

Settings are written out here rather than read from the reproduction's configuration,
so moving or retuning that configuration cannot silently change what is pinned. They
are the reproduction's as of today: repulsion ``paper`` (eq. 6 as printed) for the
paper-step runs with alpha 0.028284 (Newton), 0.014142 (gd) and 0.007071 (momentum) rad
and a stall window of 1000, and the default safeguarded Newton on the scene's own
``paper_c1`` repulsion, run on past the goal to settle.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from newtonapf import PlanResult, solve
from newtonapf.scene import Scene, read_toml, scene_from_dict

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "paper_test2.toml"


def load_test2(profile: str | None = None) -> Scene:
    """The shipped Test 2 scene, optionally with another repulsion profile."""
    data = read_toml(SCENE)
    if profile is not None:
        data.setdefault("field", {})["repulsion"] = profile
    return scene_from_dict(data, source=str(SCENE))


def run(scene: Scene, **overrides) -> PlanResult:
    """``solve`` with some of the scene's ``[solver]`` keys replaced."""
    return solve(scene.problem, scene.q0, scene.with_overrides(**overrides).settings)


def test_scene_as_shipped_safeguarded_newton():
    r = run(load_test2())
    assert (r.reason, r.iterations, r.safety_cuts) == ("goal", 12, 0)


def test_scene_as_shipped_paper_step_newton():
    # The library's default alpha, 0.02 rad, on the scene's default profile paper_c2
    # (91 with paper_c1, whose curvature jumps at rho1).
    r = run(load_test2(), step="paper")
    assert (r.reason, r.iterations, r.safety_cuts) == ("goal", 81, 0)


def test_reproduction_safeguarded_newton_settles():
    # 19 -> 18 with the Cholesky-only positive-definite rule (solver/newton.py): on
    # indefinite steps the shift is within 1.001 of 2 |mu_min| instead of exactly it.
    r = run(load_test2("paper_c1"), stop_at_goal=False, max_iterations=200)
    assert (r.reason, r.goal_iteration, r.iterations, r.safety_cuts) == ("settled", 12, 18, 0)


@pytest.mark.parametrize(
    "method, alpha, iterations",
    [
        ("newton", 0.028284, 117),
        ("momentum", 0.007071, 1524),
        ("gd", 0.014142, 9382),
    ],
)
def test_reproduction_paper_step(method, alpha, iterations):
    r = run(load_test2("paper"), method=method, step="paper", alpha=alpha, stall_window=1000,
            max_iterations=60000)
    assert (r.reason, r.iterations, r.safety_cuts) == ("goal", iterations, 0)
