"""The paper's figures and tables are written from short runs on the Test 2 scene."""

from __future__ import annotations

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
from newtonapf.reproduce import figures, tables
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


def test_scene_geometry_reads_the_problem(scene):
    np.testing.assert_allclose(scene.obstacles, OBSTACLES)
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
