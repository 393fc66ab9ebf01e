"""Figures of one planning run: the arm among its obstacles, its clearances, its joints.

:func:`plot_run` writes three PNGs, for ``newtonapf plan SCENE --plot DIR``:

- ``configurations.png``: the start, the end and a few iterates between them with the
  obstacles and the goal. Planar scenes are drawn on one axes by
  :func:`newtonapf.reproduce.figures.draw_scene`; spatial ones from three viewpoints
  (isometric, front, top) with orthographic projection and equal aspect.
- ``clearance.png``: every link's clearance ``rho - rho0`` [m] to its nearest obstacle
  and the self-collision minimum, over the iterations.
- ``joints.png``: every joint angle [rad] over the iterations against its limits.

Figures are :class:`matplotlib.figure.Figure` objects rendered by Agg; nothing here
touches pyplot's global state or selects a backend.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from scipy.spatial import ConvexHull, QhullError

from newtonapf.errors import InputError
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.repulsion import ObstacleRepulsion

# The house style (fonts, grid) of the paper's figures, kept in one place.
from newtonapf.figstyle import HOUSE_STYLE
from newtonapf.geometry.obstacles import ObstacleSet
from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Mesh, Shape, Sphere
from newtonapf.kinematics.base import Robot
from newtonapf.kinematics.planar import PlanarChain
from newtonapf.problem import Problem
from newtonapf.reproduce.figures import SceneGeometry, draw_scene, scene_legend, scene_limits
from newtonapf.solver.run import PlanResult, SolverSettings

DPI = 110
"""Resolution of every PNG [dots per inch]."""

MAX_PANELS = 12
"""Joints up to which ``joints.png`` has one panel per joint; above, one shared axes."""

MAX_LEGEND_LINKS = 20
"""Links up to which ``clearance.png`` names every link; above, only the nearest few."""

_OBSTACLE_COLOR = "firebrick"
_GOAL_COLOR = "tab:green"
_END_COLOR = "tab:blue"
_VIEWS = (
    ("Isometric", 25.0, -55.0, None),
    ("Front (x-z)", 0.0, -90.0, "y"),
    ("Top (x-y)", 90.0, -90.0, "z"),
)
"""Spatial viewpoints: (title, elevation [deg], azimuth [deg], axis seen end-on or None)."""


class RunScene(Protocol):
    """What :func:`plot_run` reads of a scene; a :class:`~newtonapf.scene.build.Scene` is one.

    A scene may also have ``settings`` (:class:`~newtonapf.solver.run.SolverSettings`);
    its goal tolerance is then drawn, else the default tolerance.
    """

    @property
    def name(self) -> str:
        """Display name."""

    @property
    def problem(self) -> Problem:
        """The planning problem that was solved."""


def plot_run(scene: RunScene, result: PlanResult, out_dir: str | Path) -> list[Path]:
    """Write ``configurations.png``, ``clearance.png`` and ``joints.png`` for one run.

    Args:
        scene: The scene that was solved: its ``name`` and ``problem`` are read.
        result: The run, from :func:`newtonapf.solver.solve` on ``scene.problem``.
        out_dir: Output directory, created if missing.

    Returns:
        The three paths, in the order above.

    Raises:
        InputError: If the robot is neither a planar chain nor a 3-D robot.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    problem, name = scene.problem, scene.name
    makers: list[tuple[str, Callable[[], Figure]]] = [
        ("configurations.png",
         lambda: configurations_figure(problem, result, name, _goal_tolerance(scene))),
        ("clearance.png", lambda: clearance_figure(problem, result, name)),
        ("joints.png", lambda: joints_figure(problem.robot, result, name, _joint_band(problem))),
    ]
    paths = []
    with mpl.rc_context({**HOUSE_STYLE, "figure.dpi": DPI, "savefig.dpi": DPI}):
        for filename, make in makers:
            paths.append(_save(make(), out / filename))
    return paths


# ---------------------------------------------------------------- shared helpers


def _goal_tolerance(scene: RunScene) -> float:
    """The scene's goal tolerance [m], or the solver's default without settings."""
    settings = getattr(scene, "settings", None)
    return float(settings.tolerance if settings is not None else SolverSettings().tolerance)


def _influence_band(problem: Problem) -> float | None:
    """Width ``rho1 - rho0`` [m] of the obstacle repulsion band; None without one."""
    b = next((f.barrier for f in problem.fields if isinstance(f, ObstacleRepulsion)), None)
    return None if b is None else b.rho1 - b.rho0


def _joint_band(problem: Problem) -> float | None:
    """``rho1`` [rad] of the joint-limit repulsion: where it starts pushing; None without."""
    return next(
        (f.barrier.rho1 for f in problem.fields if isinstance(f, JointLimitRepulsion)), None
    )


def _figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches with constrained layout."""
    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def _save(fig: Figure, path: Path) -> Path:
    """Render ``fig`` to the PNG ``path`` with Agg and return the path."""
    fig.savefig(path, dpi=DPI, facecolor="white")
    return path


def _title(name: str, result: PlanResult, what: str) -> str:
    """``"<name>: <what>"`` over a line with the run's outcome."""
    outcome = "goal reached" if result.converged else f"goal not reached ({result.reason})"
    return (f"{name}: {what}\n{result.iterations} iterations, {outcome}, "
            f"final error {result.final_error:.3g} m")


def _colors(n: int) -> np.ndarray:
    """(n, 4) distinct RGBA colours: tab10 up to 10 lines, a turbo ramp above."""
    if n <= 10:
        return mpl.colormaps["tab10"](np.arange(n))
    return mpl.colormaps["turbo"](np.linspace(0.05, 0.95, n))


def snapshot_indices(result: PlanResult, n: int = 6) -> np.ndarray:
    """Iterates drawn in ``configurations.png``: start, end and evenly spaced ones between.

    Args:
        result: The run.
        n: How many iterates, start and end included (fewer for a shorter run).

    Returns:
        (K,) sorted unique iterate indices into ``result.q``, K <= n.
    """
    return np.unique(np.linspace(0, len(result.q) - 1, n).round().astype(int))


@dataclass(frozen=True)
class _Look:
    """How one drawn configuration looks, in the planar and the spatial figure alike.

    Attributes:
        color: Matplotlib colour.
        alpha: Opacity.
        width: Line width [pt] (the spatial figure scales it by the link radius).
        style: Line style.
        label: Legend label, or ``"_"``-prefixed for none.
    """

    color: Any
    alpha: float
    width: float
    style: str
    label: str

    def line_kwargs(self) -> dict[str, Any]:
        """Line2D keyword arguments."""
        return {"color": self.color, "alpha": self.alpha, "lw": self.width,
                "ls": self.style, "label": self.label}


def _snapshot_looks(idx: np.ndarray) -> list[_Look]:
    """Start grey and dashed, end solid blue, those between light blue fading in."""
    start = _Look("0.35", 1.0, 1.2, "--", "Start (iteration 0)")
    if len(idx) == 1:
        return [start]
    between = [_Look(_END_COLOR, float(a), 1.0, "-", "_between")
               for a in np.linspace(0.3, 0.6, len(idx) - 2)]
    if between:
        shown = ", ".join(str(i) for i in idx[1:-1])
        between[0] = replace(between[0], label=f"Iterations {shown}")
    end = _Look(_END_COLOR, 1.0, 1.8, "-", f"End (iteration {idx[-1]})")
    return [start, *between, end]


# ---------------------------------------------------------------- configurations.png


def configurations_figure(
    problem: Problem, result: PlanResult, name: str, tolerance: float = 0.01
) -> Figure:
    """Start, end and a few iterates between them, with the obstacles and the goal.

    Args:
        problem: The problem that was solved.
        result: The run.
        name: Scene name for the title.
        tolerance: Goal tolerance [m], drawn as the planar goal circle.

    Returns:
        The figure: one axes for a :class:`PlanarChain`, three 3-D views otherwise.

    Raises:
        InputError: If the robot is neither a planar chain nor a 3-D robot.
    """
    if isinstance(problem.robot, PlanarChain):
        return _planar_configurations(problem, result, name, tolerance)
    if problem.robot.dim == 3:
        return _spatial_configurations(problem, result, name)
    raise InputError("plot", f"cannot draw a {problem.robot.dim}-D {type(problem.robot).__name__}")


def _planar_configurations(
    problem: Problem, result: PlanResult, name: str, tolerance: float
) -> Figure:
    """The planar figure, drawn by :func:`~newtonapf.reproduce.figures.draw_scene`."""
    geom = SceneGeometry.from_problem(problem, tolerance)
    idx = snapshot_indices(result)
    qs = result.q[idx]
    styles = [look.line_kwargs() for look in _snapshot_looks(idx)]
    fig = _figure(8.0, 5.6)
    ax = fig.add_subplot()
    lines = draw_scene(
        ax, geom.robot, qs, geom.obstacles, geom.goal, rho0=geom.rho0, rho1=geom.rho1,
        tolerance=geom.tolerance, styles=styles,
        limits=scene_limits(geom, qs, points=result.p_ee),
    )
    (trace,) = ax.plot(*result.p_ee.T, ":", color="0.3", lw=0.9, label="End-effector path")
    scene_legend(ax, geom.rho0, geom.rho1, geom.tolerance, [*lines, trace])
    ax.set_title(_title(name, result, "configurations"))
    return fig


@dataclass
class _Solids:
    """Obstacle geometry in world coordinates, ready to draw on every 3-D view.

    Attributes:
        surfaces: Parametric surfaces (X, Y, Z), each (k, n) [m]: spheres, capsules.
        faces: Polygons, each (k, 3) [m]: box faces, hull triangles.
        planes: Half-space boundaries clipped to the view, each (k, 3) [m].
        points: Point obstacles (radius 0), each (3,) [m].
        extent: Points the axes must hold, each (k, 3) [m].
        kinds: Legend entries of what was drawn, in order of appearance.
        notes: Legend notes on what was not drawn.
    """

    surfaces: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    faces: list[np.ndarray] = field(default_factory=list)
    planes: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)
    extent: list[np.ndarray] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def kind(self, label: str) -> None:
        """Name a kind of obstacle in the legend once."""
        if label not in self.kinds:
            self.kinds.append(label)


def _perpendicular_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) that with the unit vector ``u`` (3,) form an orthonormal frame."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def capsule_surface(
    a: np.ndarray, b: np.ndarray, radius: float, n: int = 16
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface grid of the capsule of axis ``a``-``b`` (a sphere when they coincide).

    One grid covers both hemispherical caps and the cylinder between them: the polar
    angle runs from the pole behind ``a`` to the pole beyond ``b``.

    Args:
        a: (3,) axis start [m].
        b: (3,) axis end [m].
        radius: Radius [m].
        n: Points around the axis; ``n // 2`` on each cap's meridian.

    Returns:
        X, Y, Z: each (2 k, n) with ``k = max(n // 2, 2)`` [m], for
        ``Axes3D.plot_surface``.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ab = b - a
    length = float(np.linalg.norm(ab))
    u = ab / length if length > 0 else np.array([0.0, 0.0, 1.0])
    e1, e2 = _perpendicular_basis(u)
    k = max(n // 2, 2)
    phi = np.concatenate((np.linspace(0.0, np.pi / 2, k), np.linspace(np.pi / 2, np.pi, k)))
    center = np.where((np.arange(2 * k) < k)[:, None], a, b)  # (2k, 3)
    theta = np.linspace(0.0, 2.0 * np.pi, n)
    ring = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2  # (n, 3)
    pts = center[:, None, :] + radius * (
        np.sin(phi)[:, None, None] * ring[None] - np.cos(phi)[:, None, None] * u
    )
    return pts[..., 0], pts[..., 1], pts[..., 2]


def _add_sphere(s: Sphere, solids: _Solids) -> None:
    """A sphere as a surface, a point (radius 0) as a marker."""
    c, r = s.center, s.radius
    if r > 0:
        solids.surfaces.append(capsule_surface(c, c, r))
    else:
        solids.points.append(c)
    solids.extent.append(np.stack((c - r, c + r)))
    solids.kind("Sphere" if r > 0 else "Point obstacle")


_BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
"""Corner indices of the six faces of :data:`_BOX_CORNERS`, each in cyclic order."""


def _add_box(s: Box, solids: _Solids) -> None:
    """A box as its six faces."""
    corners = (_BOX_CORNERS * s.half_extents) @ s.rotation.T + s.center
    solids.faces.extend(corners[list(f)] for f in _BOX_FACES)
    solids.extent.append(corners)
    solids.kind("Box")


def _add_capsule(s: Capsule, solids: _Solids) -> None:
    """A capsule obstacle as a surface."""
    a, b, r = s.a, s.b, s.radius
    solids.surfaces.append(capsule_surface(a, b, r))
    solids.extent.append(np.stack((a - r, a + r, b - r, b + r)))
    solids.kind("Capsule")


def _add_mesh(s: Mesh, solids: _Solids) -> None:
    """A mesh as the triangles of its convex hull, which is what the distances use."""
    try:
        import coal  # the spatial extra, which every mesh obstacle needs

        v = np.asarray(coal.MeshLoader().load(s.file, s.scale).vertices(), dtype=float)
        simplices = ConvexHull(v).simplices
    except (ImportError, ValueError, RuntimeError, QhullError):
        solids.notes.append(f"Mesh {Path(s.file).name} not drawn")
        return
    w = v @ s.rotation.T + s.position
    solids.faces.extend(w[t] for t in simplices)
    solids.extent.append(w)
    solids.kind("Mesh (convex hull)")


_SOLIDS: dict[type, Callable[[Any, _Solids], None]] = {
    Sphere: _add_sphere, Capsule: _add_capsule, Box: _add_box, Mesh: _add_mesh,
}
"""The drawer of each bounded shape (half-spaces are clipped to the view later)."""


def _obstacle_shapes(groups: Sequence[ObstacleSet], solids: _Solids) -> list[Shape]:
    """Every obstacle's shape (:meth:`ObstacleSet.shapes`); a group that has none is noted."""
    out: list[Shape] = []
    for group in groups:
        try:
            out += group.shapes()
        except NotImplementedError:
            solids.notes.append(f"{group.count} {type(group).__name__} not drawn")
    return out


def _plane_in_box(
    normal: np.ndarray, offset: float, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray | None:
    """The polygon (k, 3) where the plane ``normal . x = offset`` cuts the box [lo, hi].

    Returns None when the plane misses the box. The vertices are in cyclic order.
    """
    corners = lo + (hi - lo) * (_BOX_CORNERS + 1.0) / 2.0
    s = corners @ normal - offset
    pts = []
    for i in range(8):
        for j in range(i + 1, 8):
            # Box edges join corners that differ in exactly one coordinate.
            if np.count_nonzero(_BOX_CORNERS[i] != _BOX_CORNERS[j]) != 1:
                continue
            if s[i] * s[j] <= 0 and s[i] != s[j]:
                t = s[i] / (s[i] - s[j])
                pts.append(corners[i] + t * (corners[j] - corners[i]))
    if len(pts) < 3:
        return None
    p = np.unique(np.round(np.array(pts), 12), axis=0)
    if len(p) < 3:
        return None
    e1, e2 = _perpendicular_basis(normal)
    d = p - p.mean(axis=0)
    return p[np.argsort(np.arctan2(d @ e2, d @ e1))]


def _bounds(parts: Sequence[np.ndarray], pad: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(lo (3,), hi (3,)) of all points in ``parts`` (each (k, 3)), padded [m].

    The padding is ``pad`` times the largest side, at least 2 cm.
    """
    allp = np.concatenate([np.reshape(p, (-1, 3)) for p in parts])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    margin = max(pad * float(np.max(hi - lo)), 0.02)
    return lo - margin, hi + margin


def _link_extent(arms: Sequence[Sequence[Capsule]]) -> np.ndarray:
    """(4 K L, 3) ends of each link capsule's axis, widened by its radius [m]."""
    return np.array([p + sign * c.radius for links in arms for c in links
                     for p in (c.a, c.b) for sign in (-1.0, 1.0)])


def _link_widths(radii: np.ndarray, width: float) -> np.ndarray:
    """(L,) line widths [pt] of link axes: ``width`` times 0.6 to 3, by radius."""
    top = float(radii.max()) if radii.size and radii.max() > 0 else 1.0
    return width * (0.6 + 2.4 * radii / top)


def _goal_orientations(problem: Problem) -> list[np.ndarray]:
    """(3, 3) goal orientations ``R_world_goal`` of the problem's goal fields, if any."""
    return [f.R_world_goal for f in problem.goal_fields if hasattr(f, "R_world_goal")]


def _draw_triad(ax: Axes3D, origin: np.ndarray, rotation: np.ndarray, length: float,
                **kwargs: Any) -> None:
    """Axes x, y, z of a frame as red, green and blue segments of ``length`` [m]."""
    for k, color in enumerate(("tab:red", "tab:green", "tab:blue")):
        tip = origin + length * rotation[:, k]
        ax.plot(*np.stack((origin, tip)).T, color=color, **kwargs)


def _draw_solids(ax: Axes3D, solids: _Solids) -> None:
    """Half-space patches, obstacle surfaces, faces and point markers on one 3-D axes."""
    if solids.planes:
        # Fainter than the solids: seen face-on (a floor from the top) it covers the view.
        ax.add_collection3d(Poly3DCollection(
            solids.planes, facecolor=_OBSTACLE_COLOR, alpha=0.08, edgecolor="none",
        ))
        # Its outline as a line too: seen edge-on (a wall from the front) a polygon has
        # no area and draws nothing, but its outline is the wall's trace.
        for patch in solids.planes:
            loop = np.vstack((patch, patch[:1]))
            ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color="darkred", lw=1.6, alpha=0.8)
    for x, y, z in solids.surfaces:
        ax.plot_surface(x, y, z, color=_OBSTACLE_COLOR, alpha=0.35, linewidth=0,
                        shade=True, antialiased=False)
    if solids.faces:
        ax.add_collection3d(Poly3DCollection(
            solids.faces, facecolor=_OBSTACLE_COLOR, alpha=0.22, edgecolor="darkred",
            linewidths=0.4,
        ))
    if solids.points:
        p = np.array(solids.points)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "o", color=_OBSTACLE_COLOR, ms=3)


def _draw_robot(ax: Axes3D, arms: Sequence[Sequence[Capsule]], looks: Sequence[_Look]) -> None:
    """The last configuration's link capsules as light tubes to scale, then every one's axes.

    Args:
        ax: The 3-D axes.
        arms: Per configuration, its link capsules (:meth:`Robot.link_shapes`).
        looks: Per configuration, how it is drawn.
    """
    for c in arms[-1]:
        ax.plot_surface(*capsule_surface(c.a, c.b, c.radius, n=12), color=_END_COLOR,
                        alpha=0.12, linewidth=0, shade=False, antialiased=False)
    for links, look in zip(arms, looks, strict=True):
        segs = np.array([(c.a, c.b) for c in links])
        radii = np.array([c.radius for c in links])
        ax.add_collection3d(Line3DCollection(
            segs, colors=look.color, alpha=look.alpha, linestyles=look.style,
            linewidths=_link_widths(radii, look.width), capstyle="round",
        ))


def _spatial_legend(fig: Figure, looks: Sequence[_Look], solids: _Solids,
                    oriented: bool) -> None:
    """One legend for the three views, below them."""
    handles: list[Any] = [
        Line2D([], [], color=k.color, alpha=max(k.alpha, 0.5), lw=k.width * 1.5, ls=k.style,
               label=k.label)
        for k in looks if not k.label.startswith("_")
    ]
    handles.append(Patch(facecolor=_END_COLOR, alpha=0.25, label="End, link capsules to scale"))
    handles.append(Line2D([], [], ls=":", color="0.3", label="End-effector path"))
    handles.append(Line2D([], [], ls="", marker="*", ms=9, color=_GOAL_COLOR, label="Goal"))
    if oriented:
        handles.append(Line2D([], [], color="0.3", lw=2.0,
                              label="Goal frame (x, y, z = red, green, blue)"))
    handles += [Patch(facecolor=_OBSTACLE_COLOR, alpha=0.4, label=k) for k in solids.kinds]
    handles += [Patch(facecolor="none", edgecolor="none", label=n) for n in solids.notes]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4),
               frameon=False)


def _spatial_configurations(problem: Problem, result: PlanResult, name: str) -> Figure:
    """The 3-D figure: the same drawing from each of :data:`_VIEWS`."""
    robot = problem.robot
    idx = snapshot_indices(result)
    arms = [robot.link_shapes(robot.state(q)) for q in result.q[idx]]
    looks = _snapshot_looks(idx)
    solids = _Solids()
    planes = []
    for shape in _obstacle_shapes(problem.world.obstacles, solids):
        if isinstance(shape, HalfSpace):
            planes.append((shape.normal, shape.offset))
        elif type(shape) in _SOLIDS:
            _SOLIDS[type(shape)](shape, solids)
        else:
            solids.notes.append(f"a {type(shape).__name__} not drawn")
    goal = np.asarray(problem.attraction.goal, dtype=float)
    extent = [_link_extent(arms), result.p_ee, goal[None], *solids.extent]
    lo, hi = _bounds(extent)
    if planes:
        # Hold the plane point nearest the view's centre so that every plane crosses it.
        center = 0.5 * (lo + hi)
        extent += [(center - (n @ center - d) * n)[None] for n, d in planes]
        lo, hi = _bounds(extent)
        for n, d in planes:
            patch = _plane_in_box(n, d, lo, hi)
            if patch is not None:
                solids.planes.append(patch)
        solids.kind("Half-space boundary")
    orientations = _goal_orientations(problem)
    triad = 0.12 * float(np.max(hi - lo))

    fig = _figure(4.2 * len(_VIEWS), 5.2)
    for k, (title, elev, azim, end_on) in enumerate(_VIEWS):
        ax = fig.add_subplot(1, len(_VIEWS), k + 1, projection="3d")
        # Draw in the order added: the arm's axes stay visible inside the tubes.
        ax.computed_zorder = False
        _draw_solids(ax, solids)
        _draw_robot(ax, arms, looks)
        ax.plot(*result.p_ee.T, ":", color="0.3", lw=0.9)
        ax.plot(*goal[:, None], "*", color=_GOAL_COLOR, ms=10, zorder=10)
        for rotation in orientations:
            _draw_triad(ax, goal, rotation, triad, lw=2.0)
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]),
               xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=title)
        ax.set_box_aspect(tuple(hi - lo), zoom=0.88)  # room for the tick labels
        ax.set_proj_type("ortho")
        ax.view_init(elev=elev, azim=azim)
        ax.tick_params(labelsize=7, pad=0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(nbins=4))
        if end_on is not None:  # its ticks would pile up on one point
            getattr(ax, f"set_{end_on}ticks")([])
            getattr(ax, f"set_{end_on}label")("")
    _spatial_legend(fig, looks, solids, bool(orientations))
    fig.suptitle(_title(name, result, "configurations"))
    return fig


# ---------------------------------------------------------------- clearance.png


def _clearance_top(curves: np.ndarray, band: float | None) -> float:
    """Top of the clearance axes [m]: the near-zero part readable, the rest clipped.

    Args:
        curves: (T + 1, C) clearances of every drawn curve [m], inf where undefined.
        band: Obstacle influence band ``rho1 - rho0`` [m], or None.

    Returns:
        At least twice the band and 1.5 times the highest value of the lowest curve
        envelope, at most just above the largest value.
    """
    finite = curves[np.isfinite(curves)]
    nearest = np.min(np.where(np.isfinite(curves), curves, np.inf), axis=1)
    nearest = nearest[np.isfinite(nearest)]
    top = max(2.0 * (band or 0.0), 1.5 * float(nearest.max()), 0.01)
    return min(top, 1.05 * float(finite.max())) if finite.max() > 0 else top


def _labelled_links(clearance: np.ndarray, n_nearest: int = 5) -> set[int]:
    """Links named in the legend: all up to :data:`MAX_LEGEND_LINKS`, else the nearest."""
    n = clearance.shape[1]
    if n <= MAX_LEGEND_LINKS:
        return set(range(n))
    return set(np.argsort(np.min(clearance, axis=0))[:n_nearest].tolist())


FLAT_SPREAD = 0.05
"""Spread (max - min) of the self-collision minimum, as a share of its mean, below which
the legend calls the curve nearly constant."""


def nearest_self_pair(problem: Problem, result: PlanResult) -> tuple[int, int, int] | None:
    """The self-collision pair that sets the run's smallest self clearance.

    Args:
        problem: The problem that was solved.
        result: The run.

    Returns:
        ``(iteration, link_a, link_b)`` (0-based link indices), or None without self
        pairs.
    """
    cs = result.clearance_self
    pairs = problem.world.pairs
    if pairs.shape[0] == 0 or not np.isfinite(cs).any():
        return None
    k = int(np.argmin(cs))
    ev = problem.evaluate(result.q[k], value=False)
    a, b = pairs[int(np.argmin(ev.clearance.self_pairs))]
    return k, int(a), int(b)


def self_collision_label(problem: Problem, result: PlanResult) -> str:
    """Legend text of the self-collision curve: what it is, which pair sets it.

    The curve is the minimum over every checked link pair, so it is often one pair's
    distance all along (two links that the link between them holds apart); a flat line
    is then the geometry, not a stuck plot.
    """
    n = problem.world.pairs.shape[0]
    text = f"Self-collision: minimum over {n} link pairs (to ρ0 self = {problem.self_rho0:g} m)"
    found = nearest_self_pair(problem, result)
    if found is not None:
        k, a, b = found
        robot = problem.robot
        text += f"\nnearest {robot.link_name(a)} / {robot.link_name(b)} at iteration {k}"
    cs = result.clearance_self[np.isfinite(result.clearance_self)]
    mean = float(np.mean(cs)) if cs.size else 0.0
    if cs.size > 1 and mean > 0 and float(np.ptp(cs)) <= FLAT_SPREAD * mean:
        text += "\nnearly constant: that pair's spacing barely changes"
    return text


def clearance_figure(problem: Problem, result: PlanResult, name: str) -> Figure:
    """Each link's clearance ``rho - rho0`` [m] over the iterations, and the self minimum.

    One line per link (its minimum over the obstacles, ``result.clearance_links``), the
    self-collision minimum ``rho - rho0_self`` dashed black (its label names the pair
    that sets it, :func:`self_collision_label`), 0 (the forbidden distance) solid and
    ``rho1 - rho0`` (the influence distance) dotted. The y axis is linear and clipped
    above (see :func:`_clearance_top`) so that the part near 0 is readable; the legend
    then says where.

    Args:
        problem: The problem that was solved.
        result: The run.
        name: Scene name for the title.

    Returns:
        The figure.
    """
    c = result.clearance_links
    it = np.arange(c.shape[0])
    fig = _figure(8.0, 4.6)
    ax = fig.add_subplot()
    named = _labelled_links(c)
    for i, color in enumerate(_colors(c.shape[1])):
        if np.isfinite(c[:, i]).any():
            label = problem.robot.link_name(i) if i in named else f"_{i}"
            ax.plot(it, c[:, i], color=color, lw=1.0, label=label)
    curves = [c]
    if np.isfinite(result.clearance_self).any():
        ax.plot(it, result.clearance_self, "--", color="k", lw=1.3,
                label=self_collision_label(problem, result))
        curves.append(result.clearance_self[:, None])
    band = _influence_band(problem)
    ax.axhline(0.0, color="k", lw=0.9, label="ρ = ρ0 (forbidden)")
    if band is not None:
        ax.axhline(band, color="0.4", lw=0.8, ls=":",
                   label=f"ρ = ρ1 = {problem.rho0 + band:g} m (influence)")
    ax.set_xlim(0, max(it[-1], 1))
    ax.set_xlabel("Iteration")
    ax.set_ylabel("Clearance ρ - ρ0 [m]")
    stacked = np.concatenate(curves, axis=1)
    finite = stacked[np.isfinite(stacked)]
    notes: list[Any] = []
    if finite.size:
        top = _clearance_top(stacked, band)
        ax.set_ylim(min(0.0, float(finite.min())) - 0.05 * top, top)
        if finite.max() > top:
            # In the legend, not on the axes, where it would cover the curves.
            notes.append(Patch(facecolor="none", edgecolor="none",
                               label=f"y axis clipped at {top:.3g} m "
                                     f"(largest value {float(finite.max()):.3g} m)"))
    else:
        ax.text(0.5, 0.5, "No obstacle or self-collision pairs", transform=ax.transAxes,
                ha="center", va="center")
    note = "" if len(named) == c.shape[1] else f" ({len(named)} nearest of {c.shape[1]} named)"
    handles = [*ax.get_legend_handles_labels()[0], *notes]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0.0, title=f"Links{note}", ncols=1 if len(named) <= 12 else 2)
    ax.set_title(_title(name, result, "clearance of every link"))
    return fig


# ---------------------------------------------------------------- joints.png


def _shade_limits(ax: Axes, lower: float, upper: float, band: float | None) -> None:
    """Dashed lines at finite limits [rad] and the joint-limit repulsion band shaded."""
    for limit, sign in ((lower, 1.0), (upper, -1.0)):
        if not np.isfinite(limit):
            continue
        ax.axhline(limit, color="k", lw=0.8, ls="--")
        if band is not None:
            ax.axhspan(limit, limit + sign * band, color=_OBSTACLE_COLOR, alpha=0.2, lw=0)


def _limit_ylim(ax: Axes, values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    """Y limits that hold the angles and every finite limit [rad], with a margin."""
    parts = [values[np.isfinite(values)], lower[np.isfinite(lower)], upper[np.isfinite(upper)]]
    allv = np.concatenate(parts)
    span = max(float(np.ptp(allv)), 1e-3)
    ax.set_ylim(allv.min() - 0.06 * span, allv.max() + 0.06 * span)


def _joint_panels(fig: Figure, robot: Robot, result: PlanResult, band: float | None) -> None:
    """One small axes per joint, its angle against its limits."""
    n = robot.nq
    ncols = min(n, 4)
    nrows = -(-n // ncols)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    it = np.arange(len(result.q))
    for j, ax in enumerate(axes):
        if j >= n:
            ax.set_visible(False)
            continue
        _shade_limits(ax, robot.lower[j], robot.upper[j], band)
        ax.plot(it, result.q[:, j], color=_END_COLOR, lw=1.2)
        _limit_ylim(ax, result.q[:, j], robot.lower[j : j + 1], robot.upper[j : j + 1])
        ax.set_xlim(0, max(it[-1], 1))
        ax.set_title(f"q{j + 1}")
        if j % ncols == 0:
            ax.set_ylabel("[rad]")
        if j >= n - ncols:
            ax.set_xlabel("Iteration")
            ax.xaxis.set_tick_params(labelbottom=True)
    handles: list[Any] = [Line2D([], [], color=_END_COLOR, lw=1.2, label="Joint angle"),
                          Line2D([], [], color="k", lw=0.8, ls="--", label="Limit")]
    if band is not None:
        handles.append(Patch(facecolor=_OBSTACLE_COLOR, alpha=0.2,
                             label=f"Limit repulsion band ({band:g} rad)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)


def _joint_overlay(fig: Figure, robot: Robot, result: PlanResult, band: float | None) -> None:
    """Every joint on one axes, coloured by index; each distinct finite limit dashed."""
    n = robot.nq
    ax = fig.add_subplot()
    it = np.arange(len(result.q))
    colors = _colors(n)
    for lower, upper in np.unique(np.stack((robot.lower, robot.upper), axis=1), axis=0):
        _shade_limits(ax, lower, upper, band)
    for j in range(n):
        ax.plot(it, result.q[:, j], color=colors[j], lw=1.0)
    _limit_ylim(ax, result.q.ravel(), robot.lower, robot.upper)
    ax.set_xlim(0, max(it[-1], 1))
    ax.set_xlabel("Iteration")
    ax.set_ylabel("Joint angle [rad]")
    sm = ScalarMappable(norm=Normalize(1, n), cmap=mpl.colormaps["turbo"])
    fig.colorbar(sm, ax=ax, label="Joint", pad=0.01)
    if np.isfinite(robot.lower).any() or np.isfinite(robot.upper).any():
        ax.legend(handles=[Line2D([], [], color="k", lw=0.8, ls="--", label="Limit")],
                  loc="upper right")


def joints_figure(
    robot: Robot, result: PlanResult, name: str, band: float | None = None
) -> Figure:
    """Every joint angle [rad] over the iterations against its limits.

    Up to :data:`MAX_PANELS` joints get one panel each, with dashed lines at finite
    limits and the repulsion band inside them shaded; more share one axes.

    Args:
        robot: The robot.
        result: The run.
        name: Scene name for the title.
        band: Width of the joint-limit repulsion band inside each limit [rad]; None
            shades nothing.

    Returns:
        The figure.
    """
    if robot.nq <= MAX_PANELS:
        ncols = min(robot.nq, 4)
        fig = _figure(2.6 * ncols + 0.6, 2.0 * -(-robot.nq // ncols) + 1.2)
        _joint_panels(fig, robot, result, band)
    else:
        fig = _figure(8.0, 4.6)
        _joint_overlay(fig, robot, result, band)
    fig.suptitle(_title(name, result, "joint angles"))
    return fig


__all__ = [
    "DPI",
    "MAX_LEGEND_LINKS",
    "MAX_PANELS",
    "RunScene",
    "capsule_surface",
    "clearance_figure",
    "configurations_figure",
    "joints_figure",
    "nearest_self_pair",
    "plot_run",
    "self_collision_label",
    "snapshot_indices",
]
