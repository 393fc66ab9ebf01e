"""The planner's validity in one compiled call agrees with the reference path's answer.

:class:`~newtonapf.planning.validity.ConfigurationChecker` uses
:mod:`newtonapf.kernels.validity` when the problem has kernels, and the evaluations of
the reference path when it has none. Both must give the same verdict on every state
and every segment: the same distances, the same conservative advancement.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_cluttered_scene
from newtonapf.planning.validity import ConfigurationChecker
from test_kernels_planar import twins
from test_kernels_spatial import make_problem
from test_kernels_spatial import robots as robots  # noqa: F401 - the fixture


def agree(fast, ref, q0: np.ndarray, rng: np.random.Generator) -> set[str]:
    """Compare both checkers on states and segments around ``q0``; the outcomes seen."""
    cf, cr = ConfigurationChecker(fast), ConfigurationChecker(ref)
    assert cf._compiled is not None and cr._compiled is None
    seen = set()
    for scale in (0.02, 0.1, 0.3, 0.8):
        for _ in range(8):
            a = q0 + rng.normal(0.0, 0.3 * scale, q0.shape)
            b = a + rng.normal(0.0, scale, q0.shape)
            sa, sb = cf.is_valid(a), cf.is_valid(b)
            assert (sa, sb) == (cr.is_valid(a), cr.is_valid(b))
            m = cf.motion_is_valid(a, b)
            assert m == cr.motion_is_valid(a, b), (scale, a, b)
            assert cf.motion_is_valid(a, a) == cr.motion_is_valid(a, a) == sa
            if m:
                seen.add("clear")
            elif sa and sb and cf.is_valid(0.5 * (a + b)):
                seen.add("refused between clear ends")
            else:
                seen.add("refused")
    return seen


@pytest.mark.parametrize("seed", range(4))
def test_planar_validity_agrees_with_the_reference(seed, monkeypatch):
    rng = np.random.default_rng(300 + seed)
    sc = random_cluttered_scene(rng, 12, 10)
    fast, ref = twins(sc.problem, monkeypatch)
    seen = agree(fast, ref, sc.q0, rng)
    assert {"clear", "refused"} <= seen


def test_a_segment_through_a_point_is_refused_on_both_paths(monkeypatch):
    """Clear ends, a clear midpoint: only the advancement can refuse it."""
    from newtonapf.scene import scene_from_dict
    from test_planning_validity import ARM

    fast, ref = twins(scene_from_dict(ARM).problem, monkeypatch)
    a, b = np.array([-0.1, 0.0]), np.array([0.5, 0.0])
    for p in (fast, ref):
        c = ConfigurationChecker(p)
        assert c.is_valid(a) and c.is_valid(b) and c.is_valid(0.5 * (a + b))
        assert not c.motion_is_valid(a, b) and not c.motion_is_valid(b, a)
        assert c.motion_is_valid(np.array([0.1, 0.0]), np.array([0.6, 0.3]))


@pytest.mark.parametrize("name", ["iiwa14", "panda", "chain"])
def test_spatial_validity_agrees_with_the_reference(name, robots, monkeypatch):  # noqa: F811
    robot, q0 = robots[name]
    rng = np.random.default_rng(17)
    fast, ref = twins(make_problem(robot, q0, rng, kinds=("sphere", "capsule", "box",
                                                          "halfspace")), monkeypatch)
    seen = agree(fast, ref, q0, rng)
    assert {"clear", "refused"} <= seen


def test_the_compiled_motion_check_keeps_its_query_budget(monkeypatch):
    """A segment the advancement proves in some queries is refused without them."""
    rng = np.random.default_rng(301)
    sc = random_cluttered_scene(rng, 12, 10)  # its start is 8 mm from rho0
    fast, _ = twins(sc.problem, monkeypatch)
    kernel = fast._kernel
    assert kernel.motion_valid(sc.q0, sc.q0, 64) == (True, 1)
    proved = 0
    for _ in range(100):
        b = sc.q0 + rng.normal(0.0, 0.02, sc.q0.shape)
        valid, evals = kernel.motion_valid(sc.q0, b, 64)
        # The start, the end and the midpoint come first, the end again last.
        if valid and evals >= 6:
            assert kernel.motion_valid(sc.q0, b, evals)[0]
            assert not kernel.motion_valid(sc.q0, b, 0)[0]
            assert not kernel.motion_valid(sc.q0, b, evals - 6)[0]
            proved += 1
    assert proved >= 10
