"""The planner's global fallback: a U-shaped trap that Newton cannot leave and OMPL can.

The path the fallback returns is checked here without the library's distance code:
forward kinematics is the plain loop of ``conftest.fk_joints``, and the clearance is the
brute-force minimum over points sampled densely along every link, at configurations
sampled densely along every segment of the path.
"""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import fk_path
from newtonapf.cli import main
from newtonapf.planning.path import first_unsafe_segment
from newtonapf.scene import scene_from_dict
from newtonapf.solver.run import solve
from newtonapf.summary import STALLED, summarize
from test_cli import assert_one_line_error, write_scene

ROOT = Path(__file__).resolve().parents[1]

LINK = 0.375
"""Link length of the trap's arm [m] (4 links, 1.5 m reach)."""


def u_trap_points() -> list[list[float]]:
    """A U of circles open to the right, between the upright arm's tip and the goal.

    Neighbours are 0.09 m apart with radius 0.02 m: the 0.05 m gaps are narrower than
    the 2 rho0 = 0.06 m a link needs, so the U is a wall.
    """
    x0, ys = -0.35, [0.95, 1.04, 1.13, 1.22, 1.31]
    pts = [[x0, y] for y in ys]
    for x in (-0.26, -0.17):
        pts += [[x, ys[0]], [x, ys[-1]]]
    return pts


U_TRAP = {
    "name": "U trap",
    "robot": {"type": "planar", "links": 4, "link_length": LINK, "q0": "upright"},
    "goal": {"position": [-0.6, 1.1], "tolerance": 0.01},
    "obstacles": [{"type": "circle", "center": c, "radius": 0.02} for c in u_trap_points()],
    # A generous budget: the outcome then depends on the seed alone (the planner's
    # rounds count checks, not seconds), even on a loaded machine.
    "solver": {"fallback": "ompl", "global_time": 60.0},
}


def u_trap(**solver: object) -> object:
    d = json.loads(json.dumps(U_TRAP))
    d["solver"].update(solver)
    return scene_from_dict(d)


@pytest.fixture(scope="module")
def trap():
    return u_trap()


@pytest.fixture(scope="module")
def planned(trap):
    return solve(trap.problem, trap.q0, trap.settings)


def brute_clearance(rows: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                    joint_step: float = 0.003, points: int = 40) -> tuple[float, float]:
    """Smallest obstacle and self clearance along a joint path, by dense sampling.

    Every straight segment between rows is sampled so no joint moves more than
    ``joint_step`` [rad] between samples; every link at ``points`` points. Distances
    between sampled points only over-estimate the true ones, by at most half a spacing.

    Returns:
        (min over samples of point-to-obstacle-surface distance [m],
         min over samples of point-to-point distance of links two or more apart [m]).
    """
    lengths = np.full(rows.shape[1], LINK)
    t = np.linspace(0.0, 1.0, points)
    best_obstacle, best_self = np.inf, np.inf
    for a, b in zip(rows[:-1], rows[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / joint_step)))
        qs = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        j = fk_path(lengths, np.zeros(2), qs)  # (T, N + 1, 2)
        # (T, L, P, 2): points along every link at every sample
        pts = j[:, :-1, None, :] + t[None, None, :, None] * (j[:, 1:] - j[:, :-1])[:, :, None, :]
        d = np.linalg.norm(pts[..., None, :] - centers, axis=-1) - radii
        best_obstacle = min(best_obstacle, float(d.min()))
        links = pts.shape[1]
        for i in range(links):
            for k in range(i + 2, links):
                dd = np.linalg.norm(pts[:, i, :, None, :] - pts[:, k, None, :, :], axis=-1)
                best_self = min(best_self, float(dd.min()))
    return best_obstacle, best_self


def test_newton_alone_stalls_in_the_trap(trap) -> None:
    alone = dataclasses.replace(trap.settings, fallback="none")
    run = solve(trap.problem, trap.q0, alone)
    assert not run.converged and run.reason in STALLED
    s = summarize(run, trap.problem, alone)
    assert s["stall_cause"] == "obstacle" and not s["fallback_used"]
    assert s["global_planning_time"] is None and s["global_path_length"] is None
    assert run.final_error > 0.3  # held on the far side of the U


def test_the_fallback_reaches_the_goal_round_the_trap(trap, planned) -> None:
    assert planned.converged and planned.reason == "goal"
    assert planned.fallback_used and planned.local_reason in STALLED
    assert np.array_equal(planned.q[0], trap.q0)
    assert planned.final_error < trap.settings.tolerance
    s = summarize(planned, trap.problem, trap.settings)
    assert s["fallback_used"] is True and s["stall_cause"] is None
    assert 0.0 < s["global_planning_time"] < 60.0
    assert s["global_path_length"] > 0.0
    assert s["path_length"] >= s["global_path_length"] - 1e-9
    # Rows are at most one capped step apart, like a solver's iterates.
    assert np.max(np.abs(np.diff(planned.q, axis=0))) <= trap.settings.max_step + 1e-12


def test_the_fallback_path_clears_every_obstacle_by_brute_force(trap, planned) -> None:
    centers = np.array(u_trap_points())
    radii = np.full(len(centers), 0.02)
    obstacle, own = brute_clearance(planned.q, centers, radii)
    rho0 = trap.problem.rho0
    assert obstacle > rho0, f"a link came within {obstacle:.4f} m of an obstacle"
    assert own > trap.problem.self_rho0


def test_every_segment_of_the_path_passes_the_continuous_check(trap, planned) -> None:
    assert first_unsafe_segment(trap.problem, planned.q) is None


def test_the_same_seed_plans_the_same_path_and_another_seed_another() -> None:
    a = u_trap(seed=3)
    first = solve(a.problem, a.q0, a.settings)
    again = solve(a.problem, a.q0, a.settings)
    other = u_trap(seed=4)
    third = solve(other.problem, other.q0, other.settings)
    assert first.converged and again.converged and third.converged
    assert np.array_equal(first.q, again.q)
    assert first.global_path_length == again.global_path_length
    assert not (first.q.shape == third.q.shape and np.array_equal(first.q, third.q))


def test_an_impossible_budget_ends_no_path_found() -> None:
    scene = u_trap(global_time=1e-4)
    run = solve(scene.problem, scene.q0, scene.settings)
    assert run.reason == "no_path_found" and not run.converged
    assert run.fallback_used and run.local_reason in STALLED
    s = summarize(run, scene.problem, scene.settings)
    assert s["global_path_length"] is None and s["global_planning_time"] is not None
    assert s["stall_cause"] == "obstacle"  # the local run's rows, and why it stalled


def test_cli_no_path_found_exits_1(tmp_path: Path, capsys) -> None:
    d = json.loads(json.dumps(U_TRAP))
    d["solver"]["global_time"] = 1e-4
    path = write_scene(tmp_path / "trap.toml", d)
    out = tmp_path / "s.json"
    assert main(["plan", str(path), "--quiet", "--json", str(out)]) == 1
    doc = json.loads(out.read_text())
    assert doc["reason"] == "no_path_found" and doc["fallback_used"] is True


def test_cli_fallback_flag_solves_the_trap_quietly(tmp_path: Path) -> None:
    """--fallback ompl on a scene without it; no OMPL or nanobind noise on stderr."""
    d = json.loads(json.dumps(U_TRAP))
    del d["solver"]["fallback"]
    path = write_scene(tmp_path / "trap.toml", d)
    out = tmp_path / "s.json"
    p = subprocess.run(
        [sys.executable, "-m", "newtonapf.cli", "plan", str(path), "--fallback", "ompl",
         "--quiet", "--json", str(out)],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr
    # Nothing but a cold kernel cache's one-line compile notice, if the cache is cold.
    noise = [ln for ln in p.stderr.splitlines() if not ln.startswith("newtonapf: compiling")]
    assert noise == []
    assert "global fallback rrtconnect" in p.stdout
    doc = json.loads(out.read_text())
    assert doc["converged"] and doc["fallback_used"] and doc["parameters"]["fallback"] == "ompl"
    # Without the flag, the same scene stalls: the flag is what made the difference.
    assert main(["plan", str(path), "--quiet", "--json", str(out)]) == 1
    assert json.loads(out.read_text())["fallback_used"] is False


def test_a_provably_unreachable_goal_stays_exit_2(tmp_path: Path, capsys) -> None:
    d = json.loads(json.dumps(U_TRAP))
    d["goal"]["position"] = [3.0, 0.0]  # 1.5 m reach
    path = write_scene(tmp_path / "far.toml", d)
    assert main(["plan", str(path), "--fallback", "ompl"]) == 2
    assert_one_line_error(capsys.readouterr().err, "goal.position", "out of reach")


def ringed_goal() -> dict:
    """The goal inside a closed ring of points: the loader cannot prove it unreachable,
    the fallback finds no goal configuration, and plans until its budget."""
    d = json.loads(json.dumps(U_TRAP))
    d["goal"]["position"] = [0.8, 0.6]
    angles = np.linspace(0.0, 2 * np.pi, 21)[:-1]  # 0.047 m apart on a 0.15 m circle
    d["obstacles"] = [{"type": "circle", "center": [0.8 + 0.15 * float(np.cos(a)),
                                                     0.6 + 0.15 * float(np.sin(a))]}
                      for a in angles]
    return d


def test_ctrl_c_during_the_fallback_ends_the_run_interrupted(tmp_path: Path) -> None:
    path = write_scene(tmp_path / "ring.toml", ringed_goal())
    summ = tmp_path / "s.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "newtonapf.cli", "plan", str(path), "--json", str(summ),
         "--progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )
    try:
        assert proc.stderr is not None
        proc.stderr.readline()  # the local run's first progress line: it is solving
        time.sleep(8.0)  # it stalls in about a second; then the fallback plans for 60 s
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, out + err
    assert "Traceback" not in err and "leaked" not in err
    doc = json.loads(summ.read_text())
    assert doc["reason"] == "interrupted" and doc["fallback_used"] is True


def test_rounds_alternate_between_the_route_and_the_start_alone(monkeypatch) -> None:
    """Round 1 from the stalled route's rows, round 2 from its first row alone, ..."""
    from newtonapf.planning import global_plan

    calls = []
    real = global_plan.query

    def spy(checker, lower, upper, starts, goals, *args, **kwargs):
        calls.append([np.array(s) for s in starts])
        return real(checker, lower, upper, starts, goals, *args, **kwargs)

    monkeypatch.setattr(global_plan, "query", spy)
    monkeypatch.setattr(global_plan, "CHECKS_FIRST", 1)  # every round gives up at once
    scene = u_trap(global_time=3.0)
    local = solve(scene.problem, scene.q0, dataclasses.replace(scene.settings, fallback="none"))
    route = local.q
    gp = global_plan.plan_path(scene.problem, route, scene.settings)
    assert len(calls) >= 4
    for k, starts in enumerate(calls, start=1):
        if k % global_plan.START_ONLY == 0:
            assert len(starts) == 1 and np.array_equal(starts[0], route[0])
        else:
            assert len(starts) > 1 and np.array_equal(starts[0], route[0])
    assert gp.rounds >= len(calls)


def test_a_scene_the_route_misleads_is_planned_from_the_start_alone() -> None:
    """planar_random scene 14: from the stalled route's rows RRTConnect found nothing in
    10 s of CPU (2026-12-20, 4 rounds); the start-only round 4 finds a path.

    Rounds count checks, not seconds: with a large budget the outcome is the seed's.
    """
    from newtonapf.bench.draw import draw_scene
    from newtonapf.bench.suite import load_suite
    from newtonapf.planning.global_plan import plan_path

    suite = load_suite(ROOT / "suites" / "planar_random_fallback.toml")
    scene = scene_from_dict(draw_scene(suite.family, suite.params, suite.seed, 14).scene)
    local = solve(scene.problem, scene.q0, scene.settings)
    assert local.reason == "stagnation"
    gp = plan_path(scene.problem, local.q, dataclasses.replace(scene.settings,
                                                               global_time=120.0))
    assert gp.found and gp.rounds <= 4
    assert first_unsafe_segment(scene.problem, gp.path) is None
    assert np.array_equal(gp.path[0], scene.q0)


def test_a_goal_blocked_in_a_snapshot_is_given_up_at_once_when_asked() -> None:
    """A circle moved onto the goal: every goal configuration collides."""
    import copy

    from newtonapf.planning.global_plan import BLOCKED_GOAL, plan_path

    d = copy.deepcopy(U_TRAP)
    d["obstacles"].append({"type": "circle", "center": [0.9, -0.2], "radius": 0.05,
                           "velocity": [0.0, 0.02]})
    scene = scene_from_dict(d)
    world = scene.problem.world
    p = world.obstacle_positions().copy()
    p[-1] = d["goal"]["position"]  # onto the goal, after the loader's checks
    world.update(p, np.zeros_like(p))
    settings = dataclasses.replace(scene.settings, global_time=2.0)
    quick = plan_path(scene.problem, scene.q0, settings, blocked_goal=True)
    assert quick.reason == "no_path_found" and quick.goals == 0
    assert quick.ik_attempts >= BLOCKED_GOAL
    assert quick.rounds < 5
    slow = plan_path(scene.problem, scene.q0, settings)  # a plan that may not give up
    assert slow.reason == "no_path_found" and slow.goals == 0
    assert slow.ik_attempts > 2 * quick.ik_attempts


def test_a_goal_out_of_reach_is_refused_before_any_goal_configuration_is_sought() -> None:
    """The goal sampler checks the goal's reach once, as solve does, and plans nothing."""
    from newtonapf.errors import UnreachableGoalError
    from newtonapf.planning.global_plan import plan_path

    scene = u_trap(global_time=30.0)
    scene.problem.set_goal(np.array([5.0, 5.0]))  # 1.5 m of arm: far out of reach
    t0 = time.perf_counter()
    with pytest.raises(UnreachableGoalError):
        plan_path(scene.problem, scene.q0, scene.settings)
    assert time.perf_counter() - t0 < 10.0
