"""The paper's figures (Safeea et al. 2020, Figs. 1-9) drawn from recorded runs.

Every function takes :class:`~newtonapf.solver.run.PlanResult` runs and, for the
configuration plots, a :class:`SceneGeometry`, writes one file and returns its path.
Figures are built on :class:`matplotlib.figure.Figure` directly, never through pyplot, so
nothing here selects a backend or opens a window: PNGs are rendered by Agg.

Method keys follow :class:`~newtonapf.solver.run.SolverSettings`: ``newton``, ``gd`` and
``momentum`` (any other key is drawn with a neutral colour and the key as its label).

The Test 1 figures (Figs. 3-8) shade each run's approach and its stall at the local
minimum (:mod:`newtonapf.reproduce.phases`) and give both methods' joint-1 sign flips
in each window in their titles: read over the whole run, the fixed step's chatter at
the minimum would hide what the approach shows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib import cbook
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch
from matplotlib.ticker import MaxNLocator
from PIL import Image

from newtonapf.errors import InputError
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.figstyle import DPI, figure, styled
from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Mesh, Shape, Sphere
from newtonapf.kinematics.planar import PlanarChain
from newtonapf.problem import Problem
from newtonapf.reproduce.phases import Phases, caption, phases
from newtonapf.solver.run import PlanResult
from newtonapf.summary import sign_flips

_METHOD_COLOR = {"newton": "tab:blue", "gd": "tab:red", "momentum": "tab:purple"}
_METHOD_LABEL = {
    "newton": "Newton",
    "gd": "Gradient descent",
    "momentum": "Gradient descent with momentum",
}
_OBSTACLE_COLOR = "firebrick"
_GOAL_COLOR = "tab:green"
_START_STYLE = {"color": "0.35", "linestyle": "--", "linewidth": 1.0}
_ARM_DEFAULTS = {"color": "tab:blue", "marker": "o", "markersize": 2.0, "linewidth": 1.4,
                 "zorder": 3}



def _method_color(key: str) -> str:
    return _METHOD_COLOR.get(key, "0.2")


def _method_label(key: str) -> str:
    return _METHOD_LABEL.get(key, key)


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Tight: an equal-aspect axes leaves slack that differs with the scene's extent.
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.08)
    return path


@dataclass(frozen=True)
class SceneGeometry:
    """What the configuration plots draw besides the arm.

    Attributes:
        robot: The planar chain.
        obstacles: The obstacles' shapes (:meth:`ObstacleSet.shapes`), discs
            (:class:`~newtonapf.geometry.shapes.Sphere`) in the plane. An (M, 2) array
            of centres [m] is taken too, with ``radii``.
        goal: (2,) goal position [m].
        rho0: Forbidden distance around each obstacle [m].
        rho1: Influence distance of the repulsion [m]; None draws no influence circle.
        tolerance: Goal tolerance on ``|x_ef - x_goal|`` [m], drawn as the goal circle.
        radii: (M,) radii [m] of centres given as an array; None means points (radius 0).
            Unused when ``obstacles`` are shapes.
    """

    robot: PlanarChain
    obstacles: Sequence[Shape] | np.ndarray
    goal: np.ndarray
    rho0: float
    rho1: float | None = None
    tolerance: float = 0.02
    radii: np.ndarray | None = None

    def __post_init__(self) -> None:
        shapes = planar_shapes(self.obstacles, self.radii)
        goal = np.asarray(self.goal, dtype=float)
        if goal.shape != (2,):
            raise InputError("figure.goal", f"must be 2 numbers [m], got shape {goal.shape}")
        if self.rho1 is not None and self.rho1 <= self.rho0:
            raise InputError("figure.rho1", f"must be greater than rho0 = {self.rho0}")
        object.__setattr__(self, "obstacles", shapes)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "radii", np.array([c.radius for c in shapes]))

    @property
    def centers(self) -> np.ndarray:
        """(M, 2) the obstacles' centres [m]."""
        return np.array([c.center for c in self.obstacles]).reshape(-1, 2)

    @classmethod
    def from_problem(cls, problem: Problem, tolerance: float = 0.02) -> SceneGeometry:
        """The geometry of a planar problem, from its obstacles' shapes.

        Args:
            problem: A problem on a :class:`PlanarChain`.
            tolerance: Goal tolerance [m].

        Raises:
            InputError: If the robot is not planar or an obstacle is not a disc.
        """
        if not isinstance(problem.robot, PlanarChain):
            raise InputError("figure.robot", "figures draw planar chains only")
        shapes = [shape for group in problem.world.obstacles for shape in group.shapes()]
        rho1 = next(
            (f.barrier.rho1 for f in problem.fields if isinstance(f, ObstacleRepulsion)), None
        )
        return cls(problem.robot, shapes, problem.attraction.goal, problem.rho0, rho1, tolerance)


def planar_shapes(
    obstacles: Sequence[Shape] | np.ndarray, radii: np.ndarray | None = None
) -> tuple[Sphere, ...]:
    """Obstacles as the discs a planar figure draws.

    Args:
        obstacles: Shapes (:meth:`ObstacleSet.shapes`), or an (M, 2) array of centres [m].
        radii: (M,) radii [m] of centres given as an array; None means points.

    Raises:
        InputError: On a shape that is not a 2-D disc, or a malformed array.
    """
    if isinstance(obstacles, np.ndarray) or (
        len(obstacles) and not isinstance(obstacles[0], (Sphere, Capsule, Box, HalfSpace, Mesh))
    ):
        centers = np.atleast_2d(np.asarray(obstacles, dtype=float))
        if centers.size == 0:
            centers = centers.reshape(0, 2)
        if centers.ndim != 2 or centers.shape[1] != 2:
            raise InputError("figure.obstacles",
                             f"must be (M, 2) centres [m], got {centers.shape}")
        r = np.zeros(len(centers)) if radii is None else np.asarray(radii, dtype=float)
        if r.shape != (len(centers),):
            raise InputError("figure.radii", f"must have {len(centers)} entries")
        return tuple(Sphere(c, float(ri)) for c, ri in zip(centers, r, strict=True))
    out = tuple(obstacles)
    for shape in out:
        if not (isinstance(shape, Sphere) and shape.center.shape == (2,)):
            raise InputError("figure.obstacles",
                             f"planar figures draw discs only, got a {type(shape).__name__}")
    return out


# ---------------------------------------------------------------- configuration drawing


def _joints(robot: PlanarChain, q: np.ndarray) -> np.ndarray:
    """(N + 1, 2) joint positions of one configuration ``q`` (N,) [m], from its links."""
    links = robot.link_shapes(robot.state(q))
    return np.array([*(c.a for c in links), links[-1].b])


def scene_limits(
    scene: SceneGeometry,
    qs: np.ndarray,
    margin: float = 0.1,
    points: np.ndarray | None = None,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits that hold every obstacle zone, the goal and the arm at all ``qs``.

    Args:
        scene: The scene.
        qs: (K, N) configurations [rad].
        margin: Padding on every side [m].
        points: Optional (P, 2) further points to hold, e.g. an end-effector path [m].

    Returns:
        ``((x_min, x_max), (y_min, y_max))`` [m].
    """
    pts = [_joints(scene.robot, q) for q in np.atleast_2d(qs)]
    band = scene.rho1 if scene.rho1 is not None else scene.rho0
    for disc in scene.obstacles:
        pts.append(disc.center + (disc.radius + band) * np.array([[-1.0], [1.0]]))
    pts.append(scene.goal[None] + np.array([[-1.0], [1.0]]) * scene.tolerance)
    if points is not None:
        pts.append(np.asarray(points, dtype=float).reshape(-1, 2))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def draw_scene(
    ax: Axes,
    robot: PlanarChain,
    q: np.ndarray,
    obstacles: Sequence[Shape] | np.ndarray,
    goal: np.ndarray,
    *,
    rho0: float,
    rho1: float | None = None,
    tolerance: float = 0.02,
    obstacle_radii: np.ndarray | None = None,
    styles: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None = None,
    limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
    legend: bool = False,
) -> list[Line2D]:
    """Draw obstacles, goal and one or more arm configurations on ``ax``.

    Obstacles are red dots (or filled discs of their radius) inside a light disc of the
    forbidden zone ``radius + rho0`` and a dashed circle at the influence distance
    ``radius + rho1``; the goal is a green circle of the tolerance radius. The axes get
    equal aspect, labels in metres, and limits that hold everything drawn.

    Args:
        ax: The axes.
        robot: The planar chain.
        q: (N,) one configuration or (K, N) several [rad].
        obstacles: The obstacles' shapes, discs (:meth:`ObstacleSet.shapes`), or an
            (M, 2) array of centres [m] with ``obstacle_radii``.
        goal: (2,) goal position [m].
        rho0: Forbidden distance [m].
        rho1: Influence distance [m]; None draws no influence circle.
        tolerance: Goal tolerance [m].
        obstacle_radii: (M,) radii [m] of centres given as an array; None means points.
        styles: Line2D keyword arguments for the arms: one mapping for all, or one per
            configuration. Defaults to a solid blue arm with joint markers.
        limits: ``((x_min, x_max), (y_min, y_max))`` [m]; None fits the drawing.
        legend: Add a legend of obstacle, zones, goal and labelled arms.

    Returns:
        The arm polylines, one per configuration, for animation or legends.
    """
    qs = np.atleast_2d(np.asarray(q, dtype=float))
    discs = planar_shapes(obstacles, obstacle_radii)
    if styles is None:
        styles = {}
    per_arm = [styles] * len(qs) if isinstance(styles, Mapping) else list(styles)
    if len(per_arm) != len(qs):
        raise InputError("figure.styles", f"needs {len(qs)} styles, got {len(per_arm)}")

    for disc in discs:
        c, r = disc.center, disc.radius
        ax.add_patch(Circle(c, r + rho0, facecolor=_OBSTACLE_COLOR, alpha=0.18, lw=0, zorder=1))
        if rho1 is not None:
            ax.add_patch(
                Circle(c, r + rho1, fill=False, edgecolor=_OBSTACLE_COLOR, lw=0.7, ls="--",
                       alpha=0.7, zorder=1)
            )
        if r > 0:
            ax.add_patch(Circle(c, r, facecolor=_OBSTACLE_COLOR, lw=0, zorder=2))
    centers = np.array([d.center for d in discs]).reshape(-1, 2)
    ax.plot(centers[:, 0], centers[:, 1], "o", color=_OBSTACLE_COLOR, ms=3, zorder=2)
    ax.add_patch(Circle(goal, tolerance, fill=False, edgecolor=_GOAL_COLOR, lw=1.5, zorder=4))
    ax.plot(*goal, "+", color=_GOAL_COLOR, ms=5, mew=1.2, zorder=4)

    lines = []
    for qi, st in zip(qs, per_arm, strict=True):
        p = _joints(robot, qi)
        kw = {**_ARM_DEFAULTS, **cbook.normalize_kwargs(st, Line2D)}
        (line,) = ax.plot(p[:, 0], p[:, 1], **kw)
        lines.append(line)
    ax.plot(*robot.base, "s", color="k", ms=4, zorder=5)

    ax.set_aspect("equal", adjustable="box")
    ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
    if limits is None:
        scene = SceneGeometry(robot, discs, goal, rho0, rho1, tolerance)
        limits = scene_limits(scene, qs)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if legend:
        scene_legend(ax, rho0, rho1, tolerance, lines)
    return lines


def scene_legend(
    ax: Axes,
    rho0: float,
    rho1: float | None,
    tolerance: float,
    extra: Sequence[Any] = (),
) -> None:
    """A legend, right of the axes, of what :func:`draw_scene` draws.

    Args:
        ax: The axes.
        rho0: Forbidden distance [m].
        rho1: Influence distance [m] or None.
        tolerance: Goal tolerance [m].
        extra: Further artists; those with a label (not starting with ``_``) are listed.
    """
    handles = _scene_handles(rho0, rho1, tolerance)
    handles += [a for a in extra if not str(a.get_label()).startswith("_")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.03, 1.0), borderaxespad=0.0)


def _scene_handles(rho0: float, rho1: float | None, tolerance: float) -> list[Any]:
    """Legend proxies for the obstacles, their zones and the goal."""
    handles: list[Any] = [
        Line2D([], [], ls="", marker="o", ms=3, color=_OBSTACLE_COLOR, label="Obstacle"),
        Patch(facecolor=_OBSTACLE_COLOR, alpha=0.18, label=f"Forbidden zone, rho0 = {rho0:g} m"),
    ]
    if rho1 is not None:
        handles.append(
            Line2D([], [], ls="--", lw=0.7, color=_OBSTACLE_COLOR,
                   label=f"Influence distance, rho1 = {rho1:g} m")
        )
    handles.append(
        Line2D([], [], ls="", marker="o", mfc="none", ms=7, mew=1.5, color=_GOAL_COLOR,
               label=f"Goal, tolerance {tolerance:g} m")
    )
    return handles


def _draw(ax: Axes, scene: SceneGeometry, q: np.ndarray, **kwargs: Any) -> list[Line2D]:
    """:func:`draw_scene` with the geometry taken from ``scene``."""
    return draw_scene(
        ax, scene.robot, q, scene.obstacles, scene.goal, rho0=scene.rho0, rho1=scene.rho1,
        tolerance=scene.tolerance, **kwargs,
    )


def end_iteration(result: PlanResult) -> int:
    """The iterate a figure shows as the end: first within tolerance, else the last."""
    return result.goal_iteration if result.goal_iteration >= 0 else result.iterations


def _outcome(result: PlanResult) -> str:
    """``goal reached`` or ``not reached: reason``."""
    return "goal reached" if result.goal_iteration >= 0 else f"not reached: {result.reason}"


# ---------------------------------------------------------------- Fig. 1, Fig. 2


@styled
def fig1_sequence(
    path: Path, result: PlanResult, scene: SceneGeometry, n_configurations: int = 10
) -> Path:
    """Fig. 1: the arm at evenly spaced iterates of one run, later ones more opaque.

    Args:
        path: Output PNG.
        result: The run (the paper shows Test 2 with Newton's method).
        scene: The scene.
        n_configurations: How many iterates to draw, start and end included.

    Returns:
        ``path``.
    """
    end = end_iteration(result)
    idx = np.unique(np.linspace(0, end, n_configurations).round().astype(int))
    alphas = np.linspace(0.2, 1.0, len(idx))
    color = _method_color("newton")
    styles = [{"color": color, "alpha": float(a), "ms": 1.5, "lw": 1.1} for a in alphas]
    styles[-1] = {**styles[-1], "label": f"Iteration {end}, {_outcome(result)}", "lw": 1.6}
    styles[0] = {**styles[0], "label": "Iteration 0 (start)"}
    path_ee = result.p_ee[: end + 1]
    fig = figure(8.0, 5.6)
    ax = fig.add_subplot()
    lines = _draw(ax, scene, result.q[idx], styles=styles,
                  limits=scene_limits(scene, result.q[idx], points=path_ee))
    (trace,) = ax.plot(*path_ee.T, ":", color="0.3", lw=0.9, label="End-effector path")
    scene_legend(ax, scene.rho0, scene.rho1, scene.tolerance, [*lines, trace])
    ax.set_title(f"Sequence of {len(idx)} configurations, iterations 0 to {end}")
    return _save(fig, path)


@styled
def fig2_final_configurations(
    path: Path, newton: PlanResult, gd: PlanResult, scene: SceneGeometry
) -> Path:
    """Fig. 2: start (dashed), final Newton (blue) and final gradient (red) arms.

    Args:
        path: Output PNG.
        newton: Test 1 run with Newton's method.
        gd: Test 1 run with gradient descent, from the same start.
        scene: The scene.

    Returns:
        ``path``.
    """
    q = np.stack((newton.q[0], newton.q[-1], gd.q[-1]))
    styles = [
        {**_START_STYLE, "marker": "", "label": "Start"},
        {"color": _method_color("newton"),
         "label": f"Newton, iteration {newton.iterations}, {_outcome(newton)}"},
        {"color": _method_color("gd"),
         "label": f"Gradient descent, iteration {gd.iterations}, {_outcome(gd)}"},
    ]
    fig = figure(8.0, 5.6)
    ax = fig.add_subplot()
    _draw(ax, scene, q, styles=styles, legend=True)
    ax.set_title("Test 1: final configurations")
    return _save(fig, path)


# ---------------------------------------------------------------- Figs. 3-8: phases

_APPROACH_COLOR = "tab:green"
_STALL_COLOR = "0.5"


def _windows(
    result: PlanResult, key: str, windows: Mapping[str, Phases] | None
) -> tuple[Phases, Mapping[str, Phases]]:
    """This run's phases and those of every method for the caption.

    Args:
        result: The run drawn.
        key: Its method key.
        windows: Every method's phases (both Test 1 runs); None computes this run's only.
    """
    if windows is None or key not in windows:
        own = phases(result)
        return own, {**(windows or {}), key: own}
    return windows[key], windows


def _mark_phases(ax: Axes, ph: Phases) -> list[Any]:
    """Shade the approach (green) and the stall (grey) on an iteration axis.

    Returns:
        Legend proxies for the two windows.
    """
    ax.axvspan(0, ph.approach_end, color=_APPROACH_COLOR, alpha=0.12, lw=0, zorder=0)
    handles: list[Any] = [Patch(facecolor=_APPROACH_COLOR, alpha=0.25,
                                label=f"Approach, iterations 0-{ph.approach_end}")]
    if ph.stalled:
        ax.axvspan(ph.approach_end, ph.iterations, color=_STALL_COLOR, alpha=0.1, lw=0,
                   zorder=0)
        ax.axvline(ph.approach_end, color="0.25", lw=0.8, ls="--", zorder=1)
        handles.append(Patch(facecolor=_STALL_COLOR, alpha=0.3,
                             label=f"Stall at the local minimum, {ph.approach_end}-"
                                   f"{ph.iterations}"))
    return handles


def _close_up_end(windows: Mapping[str, Phases], iterations: int) -> int:
    """Last iteration of an approach close-up: three times the longest approach, >= 60."""
    longest = max(p.approach_end for p in windows.values())
    return int(min(iterations, max(3 * longest, 60)))


def _fig_joints(
    path: Path, result: PlanResult, title: str, key: str,
    windows: Mapping[str, Phases] | None,
) -> Path:
    own, windows = _windows(result, key, windows)
    n = result.q.shape[1]
    it = np.arange(len(result.q))
    stop = _close_up_end(windows, result.iterations)
    colors = mpl.colormaps["turbo"](np.linspace(0.05, 0.95, n))
    fig = figure(7.6, 6.2)
    whole, close = fig.subplots(2, 1, height_ratios=(1, 1))
    proxies = _mark_phases(whole, own)
    _mark_phases(close, own)
    for j in range(n):
        whole.plot(it, result.q[:, j], color=colors[j], lw=1.0, label=f"q{j + 1}")
        close.plot(it[: stop + 1], result.q[: stop + 1, j], color=colors[j], lw=1.0)
    whole.set_xlim(0, max(it[-1], 1))
    whole.set_title(f"Whole run: {result.iterations} iterations, {_outcome(result)}",
                    fontsize=8)
    close.set_xlim(0, max(stop, 1))
    close.set_title(f"Close-up of the approach, iterations 0-{stop}", fontsize=8)
    close.set_xlabel("Iteration")
    for ax in (whole, close):
        ax.set_ylabel("Joint angle [rad]")
    handles = [*whole.get_legend_handles_labels()[0], *proxies]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(n, 8), handlelength=1.2,
               columnspacing=1.0)
    fig.suptitle(f"{title}\n{caption(windows)}", fontsize=9)
    return _save(fig, path)


@styled
def fig3_joints_newton(
    path: Path, result: PlanResult, windows: Mapping[str, Phases] | None = None
) -> Path:
    """Fig. 3: every joint angle [rad] against iteration, Newton's method (Test 1).

    The approach and the stall at the local minimum are shaded, and a second panel
    shows the approach close up; the title gives each window's joint-1 sign flips.

    Args:
        path: Output PNG.
        result: The Newton run.
        windows: Phases of every Test 1 run by method key
            (:func:`~newtonapf.reproduce.phases.phases`), for the title; None uses this
            run's only.

    Returns:
        ``path``.
    """
    return _fig_joints(path, result, "Test 1: joint angles, Newton", "newton", windows)


@styled
def fig4_joints_gd(
    path: Path, result: PlanResult, windows: Mapping[str, Phases] | None = None
) -> Path:
    """Fig. 4: every joint angle [rad] against iteration, gradient descent (Test 1).

    Args:
        path: Output PNG.
        result: The gradient-descent run.
        windows: As for :func:`fig3_joints_newton`.

    Returns:
        ``path``.
    """
    return _fig_joints(path, result, "Test 1: joint angles, gradient descent", "gd", windows)


def _fig_joint1(
    path: Path, result: PlanResult, title: str, key: str, window: int,
    windows: Mapping[str, Phases] | None,
) -> Path:
    own, windows = _windows(result, key, windows)
    color = _method_color(key)
    stop = min(window, result.iterations)
    it = np.arange(stop + 1)
    q1 = result.q[: stop + 1, 0]
    flips = sign_flips(q1)
    fig = figure(7.6, 5.2)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    proxies = _mark_phases(top, own)
    _mark_phases(bottom, own)
    top.plot(it, q1, color=color, lw=1.0, marker="." if stop <= 120 else "", ms=3,
             label="q1")
    # The window's own range, so a small zig-zag on a large drift stays visible.
    span = max(float(np.ptp(q1)), 1e-9)
    top.set_ylim(q1.min() - 0.08 * span, q1.max() + 0.08 * span)
    top.set_ylabel("q1 [rad]")
    bottom.axhline(0.0, color="k", lw=0.7)
    bottom.plot(it[1:], np.diff(q1), color=color, lw=0.8)
    bottom.set_ylabel("Δq1 per iteration [rad]")
    bottom.set_xlabel("Iteration")
    bottom.set_xlim(0, max(stop, 1))
    top.legend(handles=proxies, loc="lower right")
    top.set_title(f"Iterations 0-{stop}: {flips} sign flips of Δq1; whole run of "
                  f"{result.iterations}: {sign_flips(result.q[:, 0])}, {_outcome(result)}",
                  fontsize=8)
    fig.suptitle(f"{title}\n{caption(windows)}", fontsize=9)
    return _save(fig, path)


@styled
def fig5_joint1_newton(
    path: Path, result: PlanResult, window: int = 300,
    windows: Mapping[str, Phases] | None = None,
) -> Path:
    """Fig. 5: close-up of joint 1 [rad] and its increments, Newton's method (Test 1).

    Args:
        path: Output PNG.
        result: The Newton run.
        window: Iterations shown from the start (the whole run when shorter); use the
            same value as for :func:`fig6_joint1_gd`.
        windows: As for :func:`fig3_joints_newton`.

    Returns:
        ``path``.
    """
    return _fig_joint1(path, result, "Test 1: joint 1, Newton", "newton", window, windows)


@styled
def fig6_joint1_gd(
    path: Path, result: PlanResult, window: int = 300,
    windows: Mapping[str, Phases] | None = None,
) -> Path:
    """Fig. 6: close-up of joint 1 [rad] and its increments, gradient descent (Test 1).

    Args:
        path: Output PNG.
        result: The gradient-descent run.
        window: Iterations shown from the start (the whole run when shorter).
        windows: As for :func:`fig3_joints_newton`.

    Returns:
        ``path``.
    """
    return _fig_joint1(path, result, "Test 1: joint 1, gradient descent", "gd", window,
                       windows)


def envelope(
    y: np.ndarray, start: int, block: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum and maximum of ``y`` over consecutive blocks of iterations.

    Args:
        y: (T + 1,) one recorded curve, indexed by iteration.
        start: First iteration to cover.
        block: Iterations per block (>= 1).

    Returns:
        ``x`` (B + 1,) block edges [iteration] and ``lo``, ``hi`` (B + 1,) each block's
        minimum and maximum, repeated at the last edge, for a ``drawstyle="steps-post"``
        or ``step="post"`` fill.
    """
    seg = np.asarray(y[start:], dtype=float)
    n = -(-len(seg) // block)
    pad = np.full(n * block - len(seg), np.nan)
    blocks = np.concatenate((seg, pad)).reshape(n, block)
    lo, hi = np.nanmin(blocks, axis=1), np.nanmax(blocks, axis=1)
    x = start + np.minimum(np.arange(n + 1) * block, len(seg) - 1)
    return x, np.append(lo, lo[-1]), np.append(hi, hi[-1])


def _block_mean(y: np.ndarray, start: int, block: int) -> tuple[np.ndarray, np.ndarray]:
    """Block edges and each block's mean, laid out as :func:`envelope`'s."""
    seg = np.asarray(y[start:], dtype=float)
    n = -(-len(seg) // block)
    means = np.array([seg[i * block:(i + 1) * block].mean() for i in range(n)])
    x = start + np.minimum(np.arange(n + 1) * block, len(seg) - 1)
    return x, np.append(means, means[-1])


def _fig_last_link(
    path: Path, result: PlanResult, title: str, key: str, influence: float | None,
    windows: Mapping[str, Phases] | None,
) -> Path:
    own, windows = _windows(result, key, windows)
    c = result.clearance_last_link
    it = np.arange(len(c))
    m = c.shape[1]
    colors = (mpl.colormaps["tab10"](np.arange(m)) if m <= 10
              else mpl.colormaps["turbo"](np.linspace(0.05, 0.95, m)))
    k, j = np.unravel_index(int(np.argmin(c)), c.shape)
    cmin = float(c[k, j])
    band = max(influence if influence is not None else 0.0, 2.0 * cmin, 0.02) * 1.3
    stop = _close_up_end(windows, result.iterations)
    start = own.approach_end if own.stalled else 0
    # About 100 blocks over the stall: each block's band is the range the chatter spans.
    block = max(1, (result.iterations - start) // 100)
    fig = figure(7.8, 6.6)
    axd = fig.subplot_mosaic([["whole", "whole"], ["approach", "stall"]])
    whole, approach, stall = axd["whole"], axd["approach"], axd["stall"]
    proxies = _mark_phases(whole, own)
    _mark_phases(approach, own)
    for jj in range(m):
        x, lo, hi = envelope(c[:, jj], 0, max(1, result.iterations // 400))
        whole.fill_between(x, lo, hi, step="post", color=colors[jj], alpha=0.45, lw=0,
                           label=f"j = {jj + 1}")
        approach.plot(it[: stop + 1], c[: stop + 1, jj], color=colors[jj], lw=1.0)
        x, lo, hi = envelope(c[:, jj], start, block)
        stall.fill_between(x, lo, hi, step="post", color=colors[jj], alpha=0.45, lw=0)
        x, mean = _block_mean(c[:, jj], start, block)
        stall.plot(x, mean, drawstyle="steps-post", color=colors[jj], lw=0.9)
    for ax in (whole, approach, stall):
        ax.axhline(0.0, color="k", lw=1.0, label="ρ = ρ0 (forbidden)")
        if influence is not None:
            ax.axhline(influence, color="0.4", lw=0.8, ls="--", label="ρ = ρ1 (influence)")
    whole.set_xlim(0, max(it[-1], 1))
    whole.set_ylabel("ρ(15, j) - ρ0 [m]" if result.q.shape[1] == 15 else "ρ(last, j) - ρ0 [m]")
    whole.set_title(f"Whole run: range of each curve over blocks of "
                    f"{max(1, result.iterations // 400)} iterations", fontsize=8)
    approach.set_xlim(0, max(stop, 1))
    approach.set_ylim(-0.1 * band, 5.0 * band)
    approach.set_title(f"Approach close-up, iterations 0-{stop}", fontsize=8)
    approach.set_ylabel("[m]")
    stall.set_xlim(start, max(result.iterations, start + 1))
    stall.set_ylim(-0.1 * band, band)
    stall.set_title(
        (f"Stall at the local minimum, iterations {start}-{result.iterations}:\n"
         if own.stalled else "Whole run, repulsion band:\n")
        + f"range (band) and mean (line) over blocks of {block}", fontsize=8)
    for ax in (approach, stall):
        ax.set_xlabel("Iteration")
    target = stall if (own.stalled and k >= start) or not own.stalled else approach
    target.plot(k, cmin, "o", mfc="none", color="k", ms=6, mew=1.2, zorder=5)
    x0, x1 = target.get_xlim()
    right = (k - x0) > 0.6 * (x1 - x0)
    target.annotate(
        f"min {cmin:.4f} m\n(obstacle {j + 1}, iteration {k})",
        (k, cmin), xytext=(0.3 if right else 0.7, 0.93), textcoords="axes fraction",
        ha="center", va="top", fontsize=7, arrowprops={"arrowstyle": "->", "lw": 0.8},
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.6"},
    )
    handles = [*whole.get_legend_handles_labels()[0], *proxies]
    fig.legend(handles=handles, loc="outside lower center", handlelength=1.5, ncols=5,
               title="Obstacle j as numbered in the paper (obstacles[j - 1] in the scene)",
               title_fontsize=8, columnspacing=1.0)
    fig.suptitle(f"{title}: {result.iterations} iterations, {_outcome(result)}\n"
                 f"{caption(windows)}", fontsize=9)
    return _save(fig, path)


@styled
def fig7_last_link_newton(
    path: Path, result: PlanResult, influence: float | None = None,
    windows: Mapping[str, Phases] | None = None,
) -> Path:
    """Fig. 7: ``rho(last, j) - rho0`` [m] for every obstacle j, Newton's method.

    Three panels: the whole run as each curve's range over short blocks of iterations,
    the approach close up, and the stall at the local minimum as ranges in the
    repulsion band, where the smallest clearance is marked. Obstacles are numbered
    from 1, as in the paper's figure.

    Args:
        path: Output PNG.
        result: The Newton run (its ``clearance_last_link`` columns are plotted).
        influence: ``rho1 - rho0`` [m] to mark where repulsion starts; None omits it.
        windows: As for :func:`fig3_joints_newton`.

    Returns:
        ``path``.
    """
    return _fig_last_link(
        path, result, "Test 1: last link to each obstacle, Newton", "newton", influence,
        windows,
    )


@styled
def fig8_last_link_gd(
    path: Path, result: PlanResult, influence: float | None = None,
    windows: Mapping[str, Phases] | None = None,
) -> Path:
    """Fig. 8: ``rho(last, j) - rho0`` [m] for every obstacle j, gradient descent.

    Args:
        path: Output PNG.
        result: The gradient-descent run.
        influence: ``rho1 - rho0`` [m] to mark where repulsion starts; None omits it.
        windows: As for :func:`fig3_joints_newton`.

    Returns:
        ``path``.
    """
    return _fig_last_link(
        path, result, "Test 1: last link to each obstacle, gradient descent", "gd",
        influence, windows,
    )


# ---------------------------------------------------------------- Fig. 9 and the GIF


def _all_limits(
    results: Mapping[str, PlanResult], scene: SceneGeometry, samples: int = 60
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Shared limits over ``samples`` evenly spaced iterates of every run."""
    qs = [r.q[np.unique(np.linspace(0, len(r.q) - 1, samples).round().astype(int))]
          for r in results.values()]
    return scene_limits(scene, np.concatenate(qs), margin=0.08)


@styled
def fig9_timeline(
    path: Path,
    results: Mapping[str, PlanResult],
    scene: SceneGeometry,
    fractions: Sequence[float] = (0.0, 0.07, 0.2, 0.5, 1.0),
) -> Path:
    """Fig. 9: a grid of snapshots, one row per method, one column per stage of its run.

    Column c of a row shows iterate ``round(fractions[c] * end)``, where ``end`` is the
    iterate that reached the goal (else the last one). The default fractions are those
    of the paper's momentum row (0, 550, 1500, 4200, 7928 of 7928).

    Args:
        path: Output PNG.
        results: Runs by method key, in row order (the paper: newton, gd, momentum).
        scene: The scene (Test 2).
        fractions: Stages of each run in [0, 1], one per column.

    Returns:
        ``path``.
    """
    fr = np.asarray(fractions, dtype=float)
    if fr.ndim != 1 or fr.size == 0 or np.any((fr < 0) | (fr > 1)):
        raise InputError("figure.fractions", "must be numbers in [0, 1]")
    limits = _all_limits(results, scene)
    rows, cols = len(results), len(fr)
    w = 2.0 * cols
    h = w / cols * (limits[1][1] - limits[1][0]) / (limits[0][1] - limits[0][0]) * rows + 0.9
    fig = figure(w, min(h, 14.0))
    axes = np.atleast_2d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False))
    for r, (key, res) in enumerate(results.items()):
        end = end_iteration(res)
        for c, f in enumerate(fr):
            ax = axes[r, c]
            k = int(round(f * end))
            _draw(ax, scene, res.q[k], styles={"color": _method_color(key), "ms": 1.5},
                  limits=limits)
            title = f"Iteration: {k}"
            if c == cols - 1:
                title += f"\n{_outcome(res)}"
            ax.set_title(title, fontsize=8)
            ax.label_outer()
            if c == 0:
                ax.set_ylabel(f"{_method_label(key)}\ny [m]")
    fig.suptitle("Test 2: time line of the three methods", fontsize=10)
    fig.legend(handles=_scene_handles(scene.rho0, scene.rho1, scene.tolerance),
               loc="outside lower center", ncols=4)
    return _save(fig, path)


def _gif_palette(colors: Sequence[str], levels: int = 12) -> Image.Image:
    """A fixed palette: each colour blended towards white, plus a grey ramp.

    One palette built from the colours drawn keeps small marks such as the goal
    circle (an adaptive palette merges them into grey) and never flickers between frames.
    """
    t = np.linspace(0.0, 1.0, levels)[:, None]
    ramps = [np.asarray(mpl.colors.to_rgb(c))[None] * (1 - t) + t for c in colors]
    greys = np.repeat(np.linspace(0.0, 1.0, 24)[:, None], 3, axis=1)
    pal = (np.concatenate([*ramps, greys]) * 255).round().astype(np.uint8)[:256]
    flat = pal.ravel().tolist()
    flat += flat[-3:] * (256 - len(pal))
    im = Image.new("P", (1, 1))
    im.putpalette(flat)
    return im


def _frame_indices(
    results: Mapping[str, PlanResult], n_frames: int, timeline: str
) -> list[tuple[int, ...]]:
    """Per frame, the iterate each run shows; consecutive duplicates removed."""
    ends = np.array([end_iteration(r) for r in results.values()])
    if timeline == "log":
        # One shared clock: the same iteration k in every panel, spaced evenly in log(1 + k).
        k = np.geomspace(1.0, ends.max() + 1.0, n_frames) - 1.0
        k[0] = 0.0
        idx = np.minimum(k.round().astype(int)[:, None], ends[None, :])
    elif timeline == "progress":
        f = np.linspace(0.0, 1.0, n_frames)
        idx = (f[:, None] * ends[None, :]).round().astype(int)
    else:
        raise InputError("figure.timeline", f"must be 'log' or 'progress', got {timeline!r}")
    frames = [tuple(int(v) for v in idx[0])]
    for row in idx[1:]:
        t = tuple(int(v) for v in row)
        if t != frames[-1]:
            frames.append(t)
    return frames


@styled
def fig_test2_side_by_side(
    path: Path,
    results: Mapping[str, PlanResult],
    scene: SceneGeometry,
    n_frames: int = 90,
    timeline: str = "log",
    frame_ms: int = 80,
    hold_ms: int = 2000,
    dpi: int = 80,
) -> Path:
    """Animated GIF of Test 2: one panel per method, all on one timeline.

    Runs differ by orders of magnitude in length, so frames follow either a shared
    iteration clock spaced evenly in ``log(1 + k)`` (``timeline="log"``: a finished run
    holds its goal configuration while slower ones continue) or each run's own
    normalised progress (``timeline="progress"``: all finish on the last frame).

    Args:
        path: Output GIF.
        results: Runs by method key, in panel order.
        scene: The scene.
        n_frames: Frames sampled before removing repeats.
        timeline: ``log`` or ``progress``.
        frame_ms: Duration of one frame [ms].
        hold_ms: Duration of the last frame [ms].
        dpi: Render resolution [dots per inch]; 80 keeps the file near 1 MB.

    Returns:
        ``path``.
    """
    frames_idx = _frame_indices(results, n_frames, timeline)
    limits = _all_limits(results, scene)
    keys = list(results)
    n = len(keys)
    aspect = (limits[1][1] - limits[1][0]) / (limits[0][1] - limits[0][0])
    fig = Figure(figsize=(3.2 * n, 3.2 * aspect + 1.5), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    arms, traces = [], []
    for ax, key in zip(axes, keys, strict=True):
        res = results[key]
        (arm,) = _draw(ax, scene, res.q[0], styles={"color": _method_color(key), "ms": 2.0},
                       limits=limits)
        (trace,) = ax.plot(*res.p_ee[:1].T, ":", color="0.3", lw=0.9)
        arms.append(arm)
        traces.append(trace)
        ax.label_outer()
        ax.set_title(f"{_method_label(key)}\nIteration: 0", fontsize=9)
    legend = [
        *_scene_handles(scene.rho0, scene.rho1, scene.tolerance),
        Line2D([], [], ls=":", color="0.3", lw=0.9, label="End-effector path"),
        Line2D([], [], ls="", marker="s", ms=4, color="k", label="Base (joint 1)"),
    ]
    fig.legend(handles=legend, loc="outside lower center", ncols=3, fontsize=8,
               frameon=False)
    canvas.draw()
    fig.set_layout_engine("none")  # freeze the layout so panels never jump between frames
    # Blit: render the static scene once, then only the arms, traces and titles per frame.
    moving = [*arms, *traces, *(ax.title for ax in axes)]
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for t in frames_idx:
        canvas.restore_region(background)
        for ax, key, arm, trace, k in zip(axes, keys, arms, traces, t, strict=True):
            res = results[key]
            p = _joints(scene.robot, res.q[k])
            arm.set_data(p[:, 0], p[:, 1])
            trace.set_data(res.p_ee[: k + 1, 0], res.p_ee[: k + 1, 1])
            status = f", {_outcome(res)}" if k == end_iteration(res) and k > 0 else ""
            ax.title.set_text(f"{_method_label(key)}\nIteration: {k}{status}")
            for artist in (trace, arm, ax.title):
                ax.draw_artist(artist)
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy()))
    palette = _gif_palette([*(_method_color(k) for k in keys), _OBSTACLE_COLOR, _GOAL_COLOR])
    gif = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    durations = [frame_ms] * (len(gif) - 1) + [hold_ms]
    gif[0].save(path, save_all=True, append_images=gif[1:], duration=durations, loop=0,
                optimize=False, disposal=1)
    return path


def write_all(
    out_dir: Path,
    test1: Mapping[str, PlanResult],
    scene1: SceneGeometry,
    test2: Mapping[str, PlanResult],
    scene2: SceneGeometry,
    window: int = 300,
) -> list[Path]:
    """Every figure and the GIF into ``out_dir``, under the paper's figure numbers.

    Args:
        out_dir: Output directory (created if missing).
        test1: Test 1 runs with keys ``newton`` and ``gd``.
        scene1: The Test 1 scene.
        test2: Test 2 runs with keys ``newton``, ``gd`` and ``momentum`` (row order).
        scene2: The Test 2 scene.
        window: Iterations shown in Figs. 5 and 6.

    Returns:
        The written paths. Figs. 3-8 share the phases of both Test 1 runs.
    """
    out = Path(out_dir)
    infl = None if scene1.rho1 is None else scene1.rho1 - scene1.rho0
    n1, g1 = test1["newton"], test1["gd"]
    w1 = {key: phases(r) for key, r in test1.items()}
    return [
        fig1_sequence(out / "fig1_sequence.png", test2["newton"], scene2),
        fig2_final_configurations(out / "fig2_final_configurations.png", n1, g1, scene1),
        fig3_joints_newton(out / "fig3_joints_newton.png", n1, w1),
        fig4_joints_gd(out / "fig4_joints_gd.png", g1, w1),
        fig5_joint1_newton(out / "fig5_joint1_newton.png", n1, window, w1),
        fig6_joint1_gd(out / "fig6_joint1_gd.png", g1, window, w1),
        fig7_last_link_newton(out / "fig7_last_link_newton.png", n1, infl, w1),
        fig8_last_link_gd(out / "fig8_last_link_gd.png", g1, infl, w1),
        fig9_timeline(out / "fig9_timeline.png", test2, scene2),
        fig_test2_side_by_side(out / "test2_side_by_side.gif", test2, scene2),
    ]
