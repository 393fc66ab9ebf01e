"""plot_run writes the three run figures for a planar scene and for the iiwa14.

Each scene is solved for real (a short run), then drawn; the PNGs must open, have a
sensible size and not be blank, and the figures must show what they claim: one line per
link with its data, the joint limits, three equal-aspect 3-D views, every obstacle kind.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from mpl_toolkits.mplot3d import Axes3D
from PIL import Image

from newtonapf import plotting
from newtonapf.defaults import default_k_rep
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    OrientationAttraction,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces, Meshes
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.problem import Problem
from newtonapf.robots import load_robot
from newtonapf.scene.build import scene_from_dict
from newtonapf.solver import PlanResult, SolverSettings, solve

FILES = ("configurations.png", "clearance.png", "joints.png")

# A tetrahedron, 0.1 m on its legs, as an ASCII STL (facet normals are recomputed).
TETRA_STL = """solid tetra
facet normal 0 0 -1
 outer loop
  vertex 0 0 0
  vertex 0.1 0 0
  vertex 0 0.1 0
 endloop
endfacet
facet normal 0 -1 0
 outer loop
  vertex 0 0 0
  vertex 0 0 0.1
  vertex 0.1 0 0
 endloop
endfacet
facet normal -1 0 0
 outer loop
  vertex 0 0 0
  vertex 0 0.1 0
  vertex 0 0 0.1
 endloop
endfacet
facet normal 1 1 1
 outer loop
  vertex 0.1 0 0
  vertex 0 0 0.1
  vertex 0 0.1 0
 endloop
endfacet
endsolid tetra
"""


@dataclass(frozen=True)
class RunScene:
    """The two attributes plot_run reads of a scene."""

    name: str
    problem: Problem


def _iiwa_problem(groups, orientation: bool = False) -> Problem:
    """The iiwa14 among ``groups``, fields built as scene.build.build_problem does."""
    robot = load_robot("iiwa14")
    fields = [
        ObstacleRepulsion(Barrier(0.03, 0.13, default_k_rep(1.0, 0.03, 0.13))),
        SelfCollisionRepulsion(Barrier(0.01, 0.05, default_k_rep(1.0, 0.01, 0.05))),
        JointLimitRepulsion(Barrier(0.0, 0.15, default_k_rep(1.0, 0.0, 0.15)),
                            robot.lower, robot.upper),
    ]
    goal_fields = (OrientationAttraction(np.array([0.0, 1.0, 0.0, 0.0])),) if orientation else ()
    return Problem(robot, World(robot, groups), PositionAttraction(np.array([0.5, 0.2, 0.5])),
                   fields, rho0=0.03, self_rho0=0.01, goal_fields=goal_fields)


IIWA_Q0 = np.array([0.0, 0.3, 0.0, -0.5, 0.0, 0.0, 0.0])
IIWA_SPHERES = Spheres([[0.55, -0.05, 0.75], [0.3, -0.35, 0.45]], [0.08, 0.06])


@pytest.fixture(scope="module")
def iiwa_run() -> tuple[RunScene, PlanResult]:
    problem = _iiwa_problem([IIWA_SPHERES])
    return RunScene("iiwa14 test", problem), solve(problem, IIWA_Q0, SolverSettings(
        max_iterations=60))


@pytest.fixture(scope="module")
def planar_run():
    """A 14-link planar chain with limits (more than MAX_PANELS joints), through the loader."""
    scene = scene_from_dict({
        "name": "planar test",
        "robot": {"type": "planar", "links": 14, "link_length": 0.15, "lower": -2.0,
                  "upper": 2.0, "q0": [1.5] + [0.0] * 13},
        "goal": {"position": [0.8, 0.9], "tolerance": 0.02},
        "obstacles": [{"center": [0.25, 1.2], "radius": 0.05},
                      {"center": [0.6, 0.6]}, {"center": [-0.3, 1.5], "radius": 0.1}],
        "solver": {"max_iterations": 80},
    })
    return scene, solve(scene.problem, scene.q0, scene.settings)


def _check_png(path: Path, min_side: int = 300) -> np.ndarray:
    """The PNG's grey pixels, after checking that it is a PNG of sensible size, not blank."""
    assert path.is_file(), path
    with Image.open(path) as im:
        assert im.format == "PNG"
        w, h = im.size
        grey = np.asarray(im.convert("L"), dtype=float)
    assert min_side <= min(w, h) and max(w, h) <= 2500, (path.name, w, h)
    # Not blank: drawn pixels with real contrast, not a uniform canvas.
    assert grey.std() > 15.0, (path.name, grey.std())
    assert np.mean(grey < 200) > 0.01, path.name
    return grey


@pytest.mark.parametrize("which", ["planar", "iiwa"])
def test_plot_run_writes_three_readable_pngs(which, planar_run, iiwa_run, tmp_path):
    scene, result = planar_run if which == "planar" else iiwa_run
    paths = plotting.plot_run(scene, result, tmp_path / "figs")
    assert [p.name for p in paths] == list(FILES)
    for p in paths:
        _check_png(p)


def test_plot_run_is_deterministic_and_shows_the_run(iiwa_run, tmp_path):
    scene, result = iiwa_run
    a = plotting.plot_run(scene, result, tmp_path / "a")
    b = plotting.plot_run(scene, result, tmp_path / "b")
    for pa, pb in zip(a, b, strict=True):
        assert np.array_equal(_check_png(pa), _check_png(pb)), pa.name
    # A different run must give a different picture: the figures depend on the data.
    shorter = solve(scene.problem, IIWA_Q0, SolverSettings(max_iterations=5))
    c = plotting.plot_run(scene, shorter, tmp_path / "c")
    assert not np.array_equal(_check_png(a[0]), _check_png(c[0]))


def test_clearance_has_one_line_per_link_with_its_data(iiwa_run):
    scene, result = iiwa_run
    robot = scene.problem.robot
    fig = plotting.clearance_figure(scene.problem, result, scene.name)
    ax = fig.axes[0]
    by_label = {ln.get_label(): ln for ln in ax.get_lines()}
    for i in range(robot.n_links):
        line = by_label[robot.link_name(i)]
        np.testing.assert_array_equal(line.get_ydata(), result.clearance_links[:, i])
    self_line = next(ln for label, ln in by_label.items() if label.startswith("Self-collision"))
    assert self_line.get_linestyle() == "--"
    np.testing.assert_array_equal(self_line.get_ydata(), result.clearance_self)
    # Zero is on the axes and the top is clipped no lower than twice the influence band.
    lo, hi = ax.get_ylim()
    assert lo < 0.0 < hi
    assert hi >= 2 * (0.13 - 0.03) - 1e-12


def test_joint_panels_show_each_joint_against_its_limits(iiwa_run):
    scene, result = iiwa_run
    robot = scene.problem.robot
    fig = plotting.joints_figure(robot, result, scene.name, band=0.15)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == robot.nq
    for j, ax in enumerate(panels):
        ys = [tuple(ln.get_ydata()) for ln in ax.get_lines()]
        assert tuple(result.q[:, j]) in ys
        assert (robot.lower[j], robot.lower[j]) in ys and (robot.upper[j], robot.upper[j]) in ys
        lo, hi = ax.get_ylim()
        assert lo < robot.lower[j] and hi > robot.upper[j]


def test_many_joints_share_one_axes(planar_run):
    scene, result = planar_run
    assert scene.problem.nq > plotting.MAX_PANELS
    fig = plotting.joints_figure(scene.problem.robot, result, scene.name)
    ax = fig.axes[0]  # the other axes is the colour bar
    data = [ln for ln in ax.get_lines() if len(ln.get_ydata()) == len(result.q)]
    assert len(data) == scene.problem.nq
    lo, hi = ax.get_ylim()
    assert lo < -2.0 and hi > 2.0


def test_planar_configurations_draw_each_snapshot(planar_run):
    scene, result = planar_run
    fig = plotting.configurations_figure(scene.problem, result, scene.name, 0.02)
    ax = fig.axes[0]
    idx = plotting.snapshot_indices(result)
    assert idx[0] == 0 and idx[-1] == result.iterations and len(idx) <= 6
    robot = scene.problem.robot
    arms = {tuple(np.round(ln.get_xdata(), 12)) for ln in ax.get_lines()}
    for k in idx:
        assert tuple(np.round(robot.state(result.q[k]).p_world_joints[:, 0], 12)) in arms


def test_spatial_views_have_equal_aspect_and_hold_the_goal(iiwa_run):
    scene, result = iiwa_run
    fig = plotting.configurations_figure(scene.problem, result, scene.name)
    views = [ax for ax in fig.axes if isinstance(ax, Axes3D)]
    assert len(views) == 3
    goal = scene.problem.attraction.goal
    for ax in views:
        spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
        aspect = np.asarray(ax.get_box_aspect())
        np.testing.assert_allclose(aspect / aspect.max(), spans / spans.max(), rtol=1e-9)
        for k, lim in enumerate((ax.get_xlim(), ax.get_ylim(), ax.get_zlim())):
            assert lim[0] < goal[k] < lim[1]


def test_every_obstacle_kind_is_drawn(tmp_path):
    stl = tmp_path / "tetra.stl"
    stl.write_text(TETRA_STL)
    groups = [
        IIWA_SPHERES,
        Boxes([[0.55, 0.35, 0.3]], [0.1, 0.1, 0.1]),
        Capsules([[-0.4, 0.4, 0.2]], [[-0.4, 0.4, 0.9]], [0.05]),
        HalfSpaces([[0.0, 0.0, 1.0]], [-0.1]),
        Meshes([stl], [[-0.4, -0.4, 0.6]], scale=2.0),
    ]
    problem = _iiwa_problem(groups, orientation=True)
    result = solve(problem, IIWA_Q0, SolverSettings(max_iterations=10))
    fig = plotting.configurations_figure(problem, result, "all kinds")
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    for kind in ("Sphere", "Box", "Capsule", "Mesh (convex hull)", "Half-space boundary",
                 "Goal frame (x, y, z = red, green, blue)"):
        assert kind in labels
    assert not any("not drawn" in t for t in labels)
    paths = plotting.plot_run(RunScene("all kinds", problem), result, tmp_path / "figs")
    _check_png(paths[0])


def test_capsule_surface_lies_at_the_radius_from_the_axis():
    a, b, r = np.array([0.1, -0.2, 0.3]), np.array([0.4, 0.2, 0.1]), 0.07
    x, y, z = plotting.capsule_surface(a, b, r)
    p = np.stack((x.ravel(), y.ravel(), z.ravel()), axis=1)
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    dist = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
    np.testing.assert_allclose(dist, r, atol=1e-12)
    # Both poles are reached: the surface spans the whole capsule along the axis.
    u = ab / np.linalg.norm(ab)
    along = (p - a) @ u
    np.testing.assert_allclose([along.min(), along.max()], [-r, np.linalg.norm(ab) + r])


def test_half_space_patch_is_the_plane_clipped_to_the_view():
    lo, hi = np.array([-1.0, -2.0, -0.5]), np.array([1.0, 2.0, 1.5])
    floor = plotting._plane_in_box(np.array([0.0, 0.0, 1.0]), 0.0, lo, hi)
    assert floor.shape == (4, 3)
    np.testing.assert_allclose(floor[:, 2], 0.0)
    np.testing.assert_allclose(np.sort(np.unique(floor[:, 0])), [-1.0, 1.0])
    np.testing.assert_allclose(np.sort(np.unique(floor[:, 1])), [-2.0, 2.0])
    # Consecutive vertices share an edge of the box: a cyclic, not a crossed, quadrilateral.
    sides = np.linalg.norm(np.diff(np.vstack((floor, floor[:1])), axis=0), axis=1)
    np.testing.assert_allclose(np.sort(sides), [2.0, 2.0, 4.0, 4.0])
    assert plotting._plane_in_box(np.array([0.0, 0.0, 1.0]), 5.0, lo, hi) is None


def _brute_segment_distance(a0, a1, b0, b1, n: int = 401) -> float:
    """Distance between two segments by dense sampling of both [m]."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    pa, pb = a0 + s * (a1 - a0), b0 + s * (b1 - b0)
    return float(np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1)))


def test_self_collision_label_names_the_pair_that_sets_the_minimum(iiwa_run):
    scene, result = iiwa_run
    problem, robot = scene.problem, scene.problem.robot
    k = int(np.argmin(result.clearance_self))
    state = robot.state(result.q[k])
    # Brute force over every checked pair: surface distance = axis distance - radii.
    rho = [
        _brute_segment_distance(state.seg_a[a], state.seg_b[a], state.seg_a[b], state.seg_b[b])
        - robot.radii[a] - robot.radii[b]
        for a, b in problem.world.pairs
    ]
    a, b = problem.world.pairs[int(np.argmin(rho))]
    label = plotting.self_collision_label(problem, result)
    assert f"{robot.link_name(a)} / {robot.link_name(b)} at iteration {k}" in label
    assert f"{problem.world.pairs.shape[0]} link pairs" in label
    assert "nearly constant" not in label or np.ptp(result.clearance_self) < 0.05 * np.mean(
        result.clearance_self)


def test_a_flat_self_collision_minimum_is_called_nearly_constant(iiwa_run):
    scene, result = iiwa_run
    flat = replace(result, clearance_self=np.full_like(result.clearance_self, 0.04))
    assert "nearly constant" in plotting.self_collision_label(scene.problem, flat)
    ramp = replace(
        result, clearance_self=np.linspace(0.08, 0.02, len(result.clearance_self)))
    assert "nearly constant" not in plotting.self_collision_label(scene.problem, ramp)


def test_clipping_is_said_in_the_legend_not_over_the_curves(iiwa_run):
    scene, result = iiwa_run
    fig = plotting.clearance_figure(scene.problem, result, scene.name)
    ax = fig.axes[0]
    top = ax.get_ylim()[1]
    assert np.nanmax(result.clearance_links[np.isfinite(result.clearance_links)]) > top
    assert not any("clipped" in t.get_text() for t in ax.texts)
    notes = [t.get_text() for t in ax.get_legend().get_texts() if "clipped" in t.get_text()]
    assert notes == [f"y axis clipped at {top:.3g} m (largest value "
                     f"{np.max(result.clearance_links[np.isfinite(result.clearance_links)]):.3g}"
                     " m)"]


def test_a_wall_seen_edge_on_is_drawn_as_its_trace():
    # The iiwa_pose wall: the solid x >= 0.75 m, seen edge-on from the front (x-z).
    wall = HalfSpaces([[-1.0, 0.0, 0.0]], [-0.75])
    problem = _iiwa_problem([wall])
    result = solve(problem, IIWA_Q0, SolverSettings(max_iterations=3))
    fig = plotting.configurations_figure(problem, result, "wall")
    front = next(ax for ax in fig.axes if ax.get_title() == "Front (x-z)")
    traces = []
    for line in front.get_lines():
        x, y, z = (np.asarray(v, dtype=float) for v in line.get_data_3d())
        if x.size >= 2 and np.allclose(x, 0.75):
            traces.append(np.ptp(z))
    # A line in the wall's plane spanning the view's height.
    lo, hi = front.get_zlim()
    assert traces and max(traces) >= 0.9 * (hi - lo)
