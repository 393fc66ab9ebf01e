"""The paper's figures and tables are written from short runs on the Test 2 scene."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from newtonapf.errors import InputError
from newtonapf.fields import Barrier, ObstacleRepulsion, PositionAttraction, SelfCollisionRepulsion
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.problem import Problem
from newtonapf.reproduce import alpha, figures, tables
from newtonapf.reproduce.phases import Phases, caption, phases
from newtonapf.solver import SolverSettings, solve
from newtonapf.summary import sign_flips

# Table 3 of the paper.
OBSTACLES = np.array([(0.2, 0.3), (0.2, 0.7), (0.15, 0.9), (0.37, 0.5), (0.6, 0.5),
                      (0.5, 1.5), (0.35, 1), (-0.1, 1.3), (0.1, 1.5), (-0.15, 1.1)])
GOAL = np.array([0.4, 1.1])


@pytest.fixture(scope="module")
def problem() -> Problem:
    robot = PlanarChain(0.2, 15)
    world = World(robot, [Spheres(OBSTACLES, 0.0)])
    fields = [ObstacleRepulsion(Barrier(0.03, 0.13, 2.5e-3, "paper")),
              SelfCollisionRepulsion(Barrier(0.01, 0.05, 2.5e-3, "paper", "self"))]
    return Problem(robot, world, PositionAttraction(GOAL, 1.0), fields, rho0=0.03, self_rho0=0.01)


@pytest.fixture(scope="module")
def runs(problem):
    out = {}
    for method, n in (("newton", 60), ("gd", 150), ("momentum", 120)):
        settings = SolverSettings(method=method, step="paper", alpha=0.01, tolerance=0.02,
                                  max_iterations=n)
        out[method] = solve(problem, problem.robot.upright(), settings)
    return out


@pytest.fixture(scope="module")
def scene(problem) -> figures.SceneGeometry:
    return figures.SceneGeometry.from_problem(problem, tolerance=0.02)


def _png(path: Path, min_side: int = 300) -> tuple[int, int]:
    assert path.is_file() and path.stat().st_size > 10_000, path
    with Image.open(path) as im:
        assert im.format == "PNG"
        w, h = im.size
    assert min_side <= min(w, h) and max(w, h) <= 3000, (path.name, w, h)
    return w, h


def test_scene_geometry_reads_the_problem(scene, problem):
    # The obstacles are the world's own shapes (geometry.shapes), not a copy of its arrays.
    shapes = problem.world.obstacles[0].shapes()
    assert len(scene.obstacles) == len(shapes) == 10
    for drawn, own in zip(scene.obstacles, shapes, strict=True):
        assert type(drawn) is type(own)
        np.testing.assert_array_equal(drawn.center, own.center)
        assert drawn.radius == own.radius
    np.testing.assert_allclose(scene.centers, OBSTACLES)
    np.testing.assert_allclose(scene.goal, GOAL)
    assert scene.rho0 == 0.03 and scene.rho1 == 0.13
    np.testing.assert_array_equal(scene.radii, np.zeros(10))


def test_scene_geometry_rejects_bad_input(scene):
    with pytest.raises(InputError, match="figure.obstacles"):
        figures.SceneGeometry(scene.robot, np.zeros((3, 3)), GOAL, 0.03)
    with pytest.raises(InputError, match="figure.rho1"):
        figures.SceneGeometry(scene.robot, OBSTACLES, GOAL, 0.03, rho1=0.02)


def test_draw_scene_draws_the_arm_at_its_joints_with_equal_aspect(scene, runs):
    fig = Figure()
    ax = fig.add_subplot()
    q = runs["newton"].q[[0, -1]]
    lines = figures.draw_scene(ax, scene.robot, q, scene.obstacles, scene.goal, rho0=scene.rho0,
                         rho1=scene.rho1)
    assert len(lines) == 2
    for line, qi in zip(lines, q, strict=True):
        xy = np.column_stack(line.get_data())
        np.testing.assert_allclose(xy, scene.robot.state(qi).p_world_joints)
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    # Every obstacle's influence circle lies inside the limits.
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < OBSTACLES[:, 0].min() - 0.13 and OBSTACLES[:, 0].max() + 0.13 < x1
    assert y0 < 0 and 3.0 < y1  # base and the upright tip


def test_sign_flips():
    assert sign_flips(np.array([0.0, 1.0, 0.0, 1.0, 0.0])) == 3
    assert sign_flips(np.linspace(0.0, 1.0, 50)) == 0
    # A pause (zero increment) between two moves the same way is not a flip.
    assert sign_flips(np.array([0.0, 1.0, 1.0, 2.0])) == 0
    assert sign_flips(np.array([0.0, 1.0, 1.0, 0.5])) == 1


def test_every_figure_is_written(tmp_path, runs, scene):
    paths = figures.write_all(tmp_path, {"newton": runs["newton"], "gd": runs["gd"]}, scene,
                        runs, scene, window=100)
    names = sorted(p.name for p in paths)
    assert names == sorted([
        "fig1_sequence.png", "fig2_final_configurations.png", "fig3_joints_newton.png",
        "fig4_joints_gd.png", "fig5_joint1_newton.png", "fig6_joint1_gd.png",
        "fig7_last_link_newton.png", "fig8_last_link_gd.png", "fig9_timeline.png",
        "test2_side_by_side.gif",
    ])
    for p in paths:
        if p.suffix == ".png":
            _png(p)
    w, h = _png(tmp_path / "fig9_timeline.png", min_side=800)  # a 3 x 5 grid
    gif = tmp_path / "test2_side_by_side.gif"
    assert 50_000 < gif.stat().st_size < 3_000_000
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.is_animated
        assert im.n_frames > 10
        assert im.size[0] > im.size[1]  # three tall panels side by side
        # Frames differ: the arms move.
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert np.any(first != last)
    # The goal's green survives the palette in the GIF.
    green = np.asarray([int(255 * c) for c in (0.17, 0.63, 0.17)])
    assert np.any(np.abs(last.astype(int) - green).max(axis=-1) < 30)


def test_gif_progress_timeline_and_bad_timeline(tmp_path, runs, scene):
    path = figures.fig_test2_side_by_side(tmp_path / "p.gif", runs, scene, n_frames=20,
                                    timeline="progress")
    with Image.open(path) as im:
        assert 10 < im.n_frames <= 20
    with pytest.raises(InputError, match="figure.timeline"):
        figures.fig_test2_side_by_side(tmp_path / "x.gif", runs, scene, timeline="linear")


def test_fig9_rejects_fractions_outside_unit_interval(tmp_path, runs, scene):
    with pytest.raises(InputError, match="figure.fractions"):
        figures.fig9_timeline(tmp_path / "f.png", runs, scene, fractions=(0.0, 1.5))


def test_table2_has_paper_and_our_numbers():
    md = tables.table2_markdown({"gd": 0.04123, "newton": 0.06789},
                           {"k_att": 1.0, "k_rep": 2.5e-3, "rho0": "0.03 m"})
    lines = md.splitlines()
    assert lines[0].startswith("| Method |") and set(lines[1]) <= {"|", "-"}
    gd = next(ln for ln in lines if ln.startswith("| Gradient descent |"))
    newton = next(ln for ln in lines if ln.startswith("| Newton |"))
    assert "0.0356" in gd and "0.0412" in gd
    assert "0.0540" in newton and "0.0679" in newton
    assert "Parameters: k_att=1, k_rep=0.0025, rho0=0.03 m" in md


def test_table4_has_paper_numbers_ratios_and_unreached_reasons():
    ours = {"newton": 40, "gd": None, "momentum": 1336, "safeguarded": 30}
    md = tables.table4_markdown(ours, {"gd": "max_iterations after 20000"}, {"alpha": 0.01})
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]]
            for ln in md.splitlines() if ln.startswith("| ")}
    assert rows["Newton"] == ["55", "1.0", "40", "1.0"]
    assert rows["Fixed step gradient descent"] == [
        "18073", "328.6", "not reached (max_iterations after 20000)", "n/a"]
    assert rows["Gradient descent with momentum"] == ["7928", "144.1", "1336", "33.4"]
    assert rows["Newton, safeguarded step (ours only)"] == ["n/a", "n/a", "30", "0.8"]
    assert "ratio to Newton" in md
    assert md.rstrip().endswith("Parameters: alpha=0.01")


def test_table4_without_a_reason_and_without_our_newton():
    md = tables.table4_markdown({"newton": None, "gd": 100}, {})
    assert "not reached (no reason given)" in md
    assert "| Gradient descent with momentum | 7928 | 144.1 | not run | n/a |" in md


def test_table_entries_from_runs(runs):
    ours, notes = tables.iterations_to_goal(runs)
    for key, r in runs.items():
        if r.goal_iteration >= 0:
            assert ours[key] == r.goal_iteration and key not in notes
        else:
            assert ours[key] is None and r.reason in notes[key]
    assert tables.min_last_link_clearance(runs["gd"]) == runs["gd"].clearance_last_link.min()


def _synthetic(run, errors, q1, goal_iteration=-1):
    """``run`` with its end-effector errors along x and its joint 1 replaced."""
    n = len(errors)
    p_ee = np.zeros((n, 2))
    p_ee[:, 0] = errors
    q = np.zeros((n, 15))
    q[:, 0] = q1
    return replace(run, q=q, p_ee=p_ee, goal=np.zeros(2), iterations=n - 1,
                   goal_iteration=goal_iteration)


def test_phases_split_a_stalled_run_where_its_error_reduction_is_done(runs):
    # Error falls 2.0 -> 0.3 over iterations 0..10 (0.17 m per iteration), then chatters
    # at 0.2-0.21 m: its largest reduction is 1.8 m.
    fall = 2.0 - 0.17 * np.arange(11)
    stall = 0.2 + 0.01 * (np.arange(40) % 2)
    q1 = np.concatenate((np.linspace(0.0, 1.0, 11), 1.0 + 0.01 * (np.arange(1, 41) % 2)))
    r = _synthetic(runs["newton"], np.concatenate((fall, stall)), q1)
    ph = phases(r)
    # 90 % of it leaves 0.18 m, an error of 0.38 m: first reached at iteration 9.5 -> 10.
    assert ph.approach_end == 10 and ph.stalled and ph.iterations == 50
    assert ph.flips_approach == 0  # joint 1 moves one way while the arm approaches
    assert ph.flips_stall == sign_flips(q1[10:]) == 39
    assert ph.stall_length == 40
    # 55 % leaves 0.81 m, an error of 1.01 m: iteration 5.8 -> 6.
    assert phases(r, fraction=0.55).approach_end == 6


def test_a_run_that_reaches_the_goal_has_no_stall(runs):
    r = _synthetic(runs["newton"], np.linspace(1.0, 0.0, 21), np.linspace(0.0, 1.0, 21),
                   goal_iteration=18)
    ph = phases(r)
    assert (ph.approach_end, ph.stalled, ph.flips_stall, ph.stall_length) == (18, False, 0, 0)
    with pytest.raises(InputError, match="figure.fraction"):
        phases(r, fraction=1.0)


def test_caption_gives_both_methods_flips_in_each_window():
    w = {"newton": Phases(44, 5000, True, 2, 3436), "gd": Phases(55, 5000, True, 22, 4944)}
    text = caption(w)
    approach, stall = text.splitlines()
    assert "Newton 2 in 0-44" in approach and "gradient descent 22 in 0-55" in approach
    assert "Newton 3436 in 44-5000" in stall and "gradient descent 4944 in 55-5000" in stall
    assert len(caption({"newton": Phases(117, 117, False, 36, 0)}).splitlines()) == 1


def test_phase_shading_covers_approach_then_stall():
    ax = Figure().add_subplot()
    handles = figures._mark_phases(ax, Phases(44, 5000, True, 2, 3436))
    spans = []
    for p in ax.patches:
        x = p.get_patch_transform().transform(p.get_path().vertices)[:, 0]
        spans.append((float(x.min()), float(x.max())))
    spans.sort()
    assert spans == [(0.0, 44.0), (44.0, 5000.0)]
    labels = [h.get_label() for h in handles]
    assert labels == ["Approach, iterations 0-44", "Stall at the local minimum, 44-5000"]


def test_envelope_holds_every_value_of_its_block():
    rng = np.random.default_rng(3)
    y = rng.normal(size=1001)
    x, lo, hi = figures.envelope(y, 100, 64)
    assert x[0] == 100 and x[-1] == 1000
    for b in range(len(x) - 1):
        block = y[100 + 64 * b: min(100 + 64 * (b + 1), 1001)]
        assert lo[b] == block.min() and hi[b] == block.max()
    assert lo[-1] == lo[-2] and hi[-1] == hi[-2]


def test_gif_has_a_legend_below_the_panels(tmp_path, runs, scene):
    path = figures.fig_test2_side_by_side(tmp_path / "g.gif", runs, scene, n_frames=12)
    with Image.open(path) as im:
        im.seek(0)
        rgb = np.asarray(im.convert("RGB")).astype(int)
    strip = rgb[int(0.9 * rgb.shape[0]):]  # below the axes and their x labels
    green = np.asarray([int(255 * c) for c in (0.17, 0.63, 0.17)])
    assert np.any(np.abs(strip - green).max(axis=-1) < 30)  # the goal's legend marker
    assert np.mean(strip.sum(axis=-1) < 200) > 0.002  # and its text


def test_parameter_line_spells_out_a_value_per_method():
    line = tables.parameter_line({"k_rep": 0.0025, "alpha": {"newton": 0.028284, "gd": 0.01}})
    assert line == "Parameters: k_rep=0.0025, alpha[newton]=0.028284, alpha[gd]=0.01"
    assert "{" not in line


def _row(test, method, alpha, cuts, reason="goal"):
    return {"test": test, "method": method, "alpha": alpha, "reason": reason,
            "iterations": 10, "safety_cuts": cuts, "min_clearance": 0.01}


def test_alpha_rule_stops_at_the_first_failure_and_prints_plain_numbers():
    grid = (0.01, 0.02, 0.04, 0.08)
    rows = []
    for a in grid:
        # Test 1: gd crosses first at 0.04, though 0.08 happens to be clean again.
        rows += [_row("test1", "newton", a, 0, "stagnation"),
                 _row("test1", "gd", a, 1 if a == 0.04 else 0, "max_iterations")]
        rows += [_row("test2", "newton", a, 0 if a < 0.08 else 3),
                 _row("test2", "gd", a, 0, "goal" if a < 0.02 else "stagnation"),
                 _row("test2", "momentum", a, 0)]
    chosen = alpha.choose(rows)
    assert chosen == {"test1": 0.02, "test2": {"newton": 0.04, "gd": 0.01, "momentum": 0.08}}
    md = alpha.markdown(rows, chosen)
    assert md.rstrip().endswith(
        "Chosen alpha [rad]: test1 (shared) 0.02; test2: newton 0.04, gd 0.01, momentum 0.08")
    assert "{" not in md
