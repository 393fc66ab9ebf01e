"""The run summary: an exact minimum clearance, why a run stalled, parameters as written."""

from __future__ import annotations

import copy
import json
import math
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from newtonapf.geometry.segments import closest_between_segments
from newtonapf.scene import load_scene, scene_from_dict
from newtonapf.solver import solve
from newtonapf.summary import exact_run_minimum, summarize
from test_scene import ROOT, TEST2

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

TEST1 = ROOT / "scenes" / "paper_test1.toml"
NO_SELF = {"self_collision": {"enabled": False}}


def run(d: dict[str, Any], **overrides: Any):
    scene = scene_from_dict(d)
    if overrides:
        scene = scene.with_overrides(**overrides)
    result = solve(scene.problem, scene.q0, scene.settings)
    return scene, result, summarize(result, scene.problem, scene.settings)


# --------------------------------------------------------------------------------------
# The minimum clearance is exact.
# --------------------------------------------------------------------------------------


def brute_force_self_clearance(problem, q: np.ndarray) -> tuple[float, tuple[int, int]]:
    """Smallest self-pair clearance at q, every pair by its closest points, no broad phase."""
    state = problem.robot.state(q)
    radii = problem.robot.radii
    pairs = problem.world.pairs
    i, j = pairs[:, 0], pairs[:, 1]
    _, _, p1, p2 = closest_between_segments(
        state.seg_a[i], state.seg_b[i], state.seg_a[j], state.seg_b[j]
    )
    rho = np.linalg.norm(p1 - p2, axis=1) - radii[i] - radii[j] - problem.self_rho0
    k = int(np.argmin(rho))
    return float(rho[k]), (int(i[k]), int(j[k]))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-1.0, 1.0), st.floats(0.0, 1.0) | st.just(math.inf)),
        min_size=1, max_size=30,
    )
)
def test_exact_minimum_from_lower_bounds(points: list[tuple[float, float]]) -> None:
    exact = np.array([e for e, _ in points])
    lower = exact - np.array([s for _, s in points])  # any slack, even no bound (-inf)
    queried = []

    def query(t: int) -> tuple[float, str]:
        queried.append(t)
        return float(exact[t]), f"pair at {t}"

    best = exact_run_minimum(lower, query)
    assert best.clearance == exact.min()
    assert exact[best.iteration] == exact.min() and best.pair == f"pair at {best.iteration}"
    # Only iterates whose bound is below the true minimum, plus at most the one that
    # has it, needed a query.
    assert all(lower[t] <= exact.min() for t in queried)


def test_exact_minimum_of_a_run_without_pairs() -> None:
    best = exact_run_minimum(np.full(4, np.inf), lambda t: pytest.fail("queried"))
    assert (best.clearance, best.iteration, best.pair) == (math.inf, -1, None)


def test_self_clearance_is_exact_where_the_run_recorded_a_bound() -> None:
    # A planar arm that bends on its way: self pairs beyond the broad phase are
    # recorded with their bounding-sphere bound, below their real distance.
    scene, result, doc = run({
        "robot": {"type": "planar", "links": 8, "link_length": 0.2, "q0": "upright"},
        "goal": {"position": [-0.2, 0.4], "tolerance": 0.005},
    })
    problem = scene.problem
    want = min(brute_force_self_clearance(problem, q)[0] for q in result.q)
    assert doc["min_clearance"] == pytest.approx(want, abs=1e-12)
    assert float(result.clearance_self.min()) < want - 1e-2  # the bound was not exact
    # The pair named has that clearance at the iterate named (there may be ties).
    a, b = (int(x.removeprefix("link ")) - 1 for x in doc["min_clearance_pair"].split("/"))
    state = problem.robot.state(result.q[doc["min_clearance_iteration"]])
    _, _, p1, p2 = closest_between_segments(
        state.seg_a[[a]], state.seg_b[[a]], state.seg_a[[b]], state.seg_b[[b]]
    )
    gap = float(np.linalg.norm(p1 - p2)) - problem.robot.radii[[a, b]].sum() - problem.self_rho0
    assert gap == pytest.approx(want, abs=1e-12)


def test_panda_shelf_names_the_closest_pair_at_its_true_clearance() -> None:
    pytest.importorskip("pinocchio")
    pytest.importorskip("coal")
    scene = load_scene(ROOT / "scenes" / "panda_shelf.toml")
    problem = scene.problem
    result = solve(problem, scene.q0, scene.settings)
    doc = summarize(result, problem, scene.settings)
    best = (math.inf, -1, "")
    for t, q in enumerate(result.q):
        own, (a, b) = brute_force_self_clearance(problem, q)
        prox = problem.world.proximity(problem.robot.state(q), np.inf, np.inf)
        obstacle = prox.obstacle_rho - problem.rho0
        li, oi = np.unravel_index(int(np.argmin(obstacle)), obstacle.shape)
        name = problem.robot.link_name
        for value, pair in ((own, f"{name(a)}/{name(b)}"),
                            (float(obstacle[li, oi]), f"{name(li)}/obstacles[{oi}]")):
            if value < best[0]:
                best = (value, t, pair)
    assert doc["min_clearance"] == pytest.approx(best[0], abs=1e-9)
    assert (doc["min_clearance_iteration"], doc["min_clearance_pair"]) == best[1:]
    # The report: the recorded bound of a far self pair (0.0403 m for
    # panda_link2_1/panda_link5_1) was taken for the minimum.
    assert float(result.clearance_self.min()) < best[0] - 1e-3


# --------------------------------------------------------------------------------------
# Why a run stalled.
# --------------------------------------------------------------------------------------


def test_no_stall_cause_when_the_run_did_not_stall() -> None:
    d = tomllib.loads(TEST2.read_text())
    _, _, doc = run(d)
    assert doc["reason"] == "goal"
    assert doc["stall_cause"] is None and doc["stall_obstacle"] is None
    _, _, doc = run(d, max_iterations=2)
    assert doc["reason"] == "max_iterations"
    assert doc["stall_cause"] is None and doc["stall_obstacle"] is None


def test_local_minimum_of_an_arm_stretched_away_from_its_goal() -> None:
    # Upright, with the goal straight below the base: the error is along the arm, the
    # attraction has no joint-space pull, and nothing else acts.
    _, _, doc = run({
        "robot": {"type": "planar", "links": 2, "link_length": 0.5, "q0": "upright"},
        "goal": {"position": [0.0, -0.5]},
        "field": NO_SELF,
    })
    assert doc["reason"] == "stagnation" and doc["final_error"] > 1.0
    assert doc["stall_cause"] == "local_minimum" and doc["stall_obstacle"] is None


@pytest.mark.parametrize("field", [True, False], ids=["barrier", "hard-clamp-only"])
def test_joint_limit_that_keeps_the_elbow_from_bending(field: bool) -> None:
    # The goal needs the elbow at about -90 deg; it may bend only 0.5 rad.
    _, result, doc = run({
        "robot": {"type": "planar", "links": 2, "link_length": 0.5, "q0": "upright",
                  "lower": [-3.0, -0.5], "upper": [3.0, 0.5]},
        "goal": {"position": [0.5, 0.5]},
        "field": {**NO_SELF, "joint_limits": {"enabled": field}},
    })
    assert doc["reason"] == "stagnation" and doc["final_error"] > 0.2
    assert result.q[-1][1] < -0.3  # pressed towards its lower limit
    assert doc["stall_cause"] == "joint_limit" and doc["stall_obstacle"] is None


@pytest.mark.parametrize(("step", "profile"), [("safeguarded", "paper_c2"),
                                               ("paper", "paper_c1")])
def test_obstacle_in_front_of_the_goal_is_named(step: str, profile: str) -> None:
    # The goal is 0.07 m from the first circle's surface, inside its influence
    # distance: the repulsion holds the end effector short of it. The second circle
    # is far from everything and must not be named. The paper's fixed step on the
    # default paper_c2 profile does not stagnate here: it alternates between two
    # configurations while the potential still falls by 1e-4 relative every 200
    # iterations, and the run ends at max_iterations; on paper_c1 it stalls.
    _, result, doc = run({
        "robot": {"type": "planar", "links": 3, "link_length": 0.3, "q0": "upright"},
        "goal": {"position": [0.5, 0.5], "tolerance": 0.001},
        "field": {**NO_SELF, "repulsion": profile},
        "obstacles": [{"type": "circle", "center": [-0.6, 0.2], "radius": 0.05},
                      {"type": "circle", "center": [0.5, 0.62], "radius": 0.05}],
    }, step=step)
    assert doc["reason"] == "stagnation" and doc["final_error"] > 0.02
    assert doc["stall_cause"] == "obstacle" and doc["stall_obstacle"] == "obstacles[1]"


def test_a_fixed_step_that_cannot_settle_is_a_step_stall() -> None:
    # Nothing but the attraction acts: the way down is open, but a fixed 0.5 rad step
    # overshoots a 1 mm tolerance for ever.
    _, _, doc = run({
        "robot": {"type": "planar", "links": 3, "link_length": 0.3, "q0": "upright"},
        "goal": {"position": [0.4, 0.3], "tolerance": 0.001},
        "field": NO_SELF,
        "solver": {"method": "gd", "step": "paper", "alpha": 0.5},
    })
    assert doc["reason"] in ("stagnation", "blocked") and not doc["converged"]
    assert doc["stall_cause"] == "step"


def test_paper_test1_stall_names_the_obstacle_that_holds_the_arm() -> None:
    """Test 1 with the paper's step stalls, the end effector beside obstacle 5 (``obstacles[4]``).

    The rule names ``obstacles[7]``, which holds links 7-8 back. That is right in the
    sense that matters to a user: restarted from the stall without that obstacle, the
    run gets much nearer the goal; without obstacle 5 it does not.
    """
    d = tomllib.loads(TEST1.read_text())
    d.setdefault("solver", {})["step"] = "paper"
    _, result, doc = run(d)
    assert doc["reason"] == "stagnation" and doc["final_error"] > 0.1
    assert doc["stall_cause"] == "obstacle" and doc["stall_obstacle"] == "obstacles[7]"

    def restart_without(k: int) -> float:
        e = copy.deepcopy(d)
        del e["obstacles"][k]
        e["robot"]["q0"] = [float(x) for x in result.q[-1]]
        return run(e)[1].final_error

    named, beside = restart_without(7), restart_without(4)
    assert named < 0.5 * doc["final_error"]
    assert named < 0.5 * beside


# --------------------------------------------------------------------------------------
# Parameters are written as the user meant them.
# --------------------------------------------------------------------------------------


def test_computed_gain_is_written_without_float_noise() -> None:
    scene = load_scene(TEST2)
    gain = next(f.barrier.gain for f in scene.problem.fields if hasattr(f, "barrier"))
    assert gain != 0.0025 and gain == pytest.approx(0.0025)  # the default's arithmetic
    result = solve(scene.problem, scene.q0, scene.settings)
    doc = summarize(result, scene.problem, scene.settings)
    assert doc["parameters"]["k_rep"] == 0.0025
    assert '"k_rep": 0.0025,' in json.dumps(doc["parameters"])
    assert doc["parameters"]["rho0"] == 0.03 and doc["parameters"]["alpha"] == 0.02
