"""The scene in viser: robot capsules, obstacles with gizmos, the goal frame, zones, paths.

Node names: ``/robot/link_<i>``, ``/obstacles/<k>`` (a transform gizmo at obstacle k's
reference point, the shape below it as ``/obstacles/<k>/shape``), ``/fixed/<k>`` for
obstacles that cannot move (half-spaces, drawn as large thin slabs), ``/goal`` (a gizmo
with the goal frame below it) and ``/path``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser

from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Mesh, Shape, Sphere
from newtonapf.viewer.geometry import (
    Bounds,
    capsule_mesh,
    capsule_pose,
    lift,
    plane_frame,
    quat_from_matrix,
    quat_z_to,
)

ROBOT_COLOR = (255, 140, 0)
"""RGB of the robot's links: orange."""

OBSTACLE_COLOR = (70, 130, 200)
"""RGB of the obstacles: blue."""

WALL_COLOR = (150, 150, 160)
"""RGB of half-spaces."""

ZONE_COLORS = {"rho0": (220, 40, 40), "rho1": (250, 220, 90)}
"""RGB of the forbidden (rho0) and influence (rho1) zones around obstacles."""

PATH_COLOR = (30, 160, 60)
"""RGB of an end-effector path."""

SLAB_THICKNESS = 0.01
"""Thickness of the slab that draws a half-space [m]."""


def _mesh_file(m: Mesh) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a mesh file in its own frame, scaled; None if unreadable."""
    try:
        import coal

        bvh = coal.MeshLoader().load(m.file, np.asarray(m.scale))
        v = np.array([bvh.vertex(i) for i in range(bvh.num_vertices)], dtype=float)
        f = np.array(
            [[t[0], t[1], t[2]] for t in (bvh.tri_indices(i) for i in range(bvh.num_tris))],
            dtype=np.uint32,
        )
    except Exception:  # a mesh the engine read but this reader cannot: draw nothing
        return None
    return v, f


class SceneDrawer:
    """Draws one scene into a viser server and keeps the drawing in step.

    Args:
        server: The viser server (its scene is shared by every client).
        links: The robot's link capsules at the start.
        obstacles: The obstacles' shapes, in world order.
        references: (M, d) each obstacle's reference point [m] (NaN rows: cannot move).
        planar: The scene is planar (gizmos move in the plane z = 0 only).
        bounds: What the scene spans, for the size of slabs and gizmos.
        gizmos: Give movable obstacles transform gizmos; without, they are plain nodes
            (replay).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        links: list[Capsule],
        obstacles: list[Shape],
        references: np.ndarray,
        planar: bool,
        bounds: Bounds,
        gizmos: bool = True,
    ) -> None:
        self.server = server
        self.scene = server.scene
        self.planar = planar
        self.bounds = bounds
        self.with_gizmos = gizmos
        self.gizmo_scale = float(np.clip(0.25 * bounds.size, 0.15, 0.6))
        self.links: list[viser.MeshHandle] = []
        self.gizmos: dict[int, viser.SceneNodeHandle] = {}
        """Obstacle k's node at its reference point: a transform gizmo, or a plain frame."""
        self.zones: list[viser.SceneNodeHandle] = []
        self.goal: viser.TransformControlsHandle | None = None
        self.path: viser.SceneNodeHandle | None = None
        self.dragging: set[str] = set()
        """Names of gizmos that a client is dragging now (the server leaves them be)."""
        # Bare segments and points (radius 0, as in the paper's planar tests) still show.
        self.min_link_radius = 0.006 * bounds.size
        self.min_obstacle_radius = 0.01 * bounds.size
        self.scene.set_up_direction("+z")
        grid = float(max(4.0, np.ceil(1.5 * bounds.size)))
        self.scene.add_grid("/grid", width=grid, height=grid, plane="xy",
                            position=(bounds.center[0], bounds.center[1], 0.0))
        for i, c in enumerate(links):
            v, f = capsule_mesh(0.5 * c.length, max(c.radius, self.min_link_radius))
            wxyz, p = capsule_pose(c)
            self.links.append(
                self.scene.add_mesh_simple(
                    f"/robot/link_{i}", v, f, color=ROBOT_COLOR, wxyz=wxyz, position=p
                )
            )
        for k, (s, ref) in enumerate(zip(obstacles, references, strict=True)):
            self._add_obstacle(k, s, ref)

    def _active_axes(self) -> tuple[bool, bool, bool]:
        return (True, True, False) if self.planar else (True, True, True)

    def _add_obstacle(self, k: int, s: Shape, ref: np.ndarray) -> None:
        if isinstance(s, HalfSpace):
            self._add_slab(k, s)
            return
        ref = lift(ref)
        if self.with_gizmos:
            gizmo = self.scene.add_transform_controls(
                f"/obstacles/{k}", scale=self.gizmo_scale, disable_rotations=True,
                active_axes=self._active_axes(), position=ref,
            )
            self._track_drag(gizmo)
        else:
            gizmo = self.scene.add_frame(f"/obstacles/{k}", show_axes=False, position=ref)
        self.gizmos[k] = gizmo
        name = f"/obstacles/{k}/shape"
        if isinstance(s, Sphere):
            self.scene.add_icosphere(name, radius=max(s.radius, self.min_obstacle_radius),
                                     color=OBSTACLE_COLOR, subdivisions=3)
        elif isinstance(s, Capsule):
            v, f = capsule_mesh(0.5 * s.length, max(s.radius, self.min_obstacle_radius))
            wxyz, mid = capsule_pose(s)
            self.scene.add_mesh_simple(name, v, f, color=OBSTACLE_COLOR, wxyz=wxyz,
                                       position=mid - ref)
        elif isinstance(s, Box):
            self.scene.add_box(name, dimensions=tuple(2.0 * s.half_extents), color=OBSTACLE_COLOR,
                               wxyz=quat_from_matrix(s.rotation), position=s.center - ref)
        elif isinstance(s, Mesh):
            mesh = _mesh_file(s)
            if mesh is not None:
                self.scene.add_mesh_simple(name, mesh[0], mesh[1], color=OBSTACLE_COLOR,
                                           wxyz=quat_from_matrix(s.rotation),
                                           position=s.position - ref)

    def _add_slab(self, k: int, s: HalfSpace) -> None:
        size = max(3.0, 1.5 * self.bounds.size)
        c = self.bounds.center
        foot = c - (float(s.normal @ c) - s.offset) * s.normal  # nearest plane point
        r = plane_frame(s.normal)
        self.scene.add_box(
            f"/fixed/{k}", dimensions=(size, size, SLAB_THICKNESS), color=WALL_COLOR,
            opacity=0.45, wxyz=quat_from_matrix(r), position=foot - 0.5 * SLAB_THICKNESS * s.normal,
        )

    def _track_drag(self, gizmo: viser.TransformControlsHandle) -> None:
        @gizmo.on_update
        def _(event: viser.TransformControlsEvent) -> None:
            if event.phase == "start":
                self.dragging.add(gizmo.name)
            elif event.phase == "end":
                self.dragging.discard(gizmo.name)

    def add_goal(
        self, position: np.ndarray, wxyz: np.ndarray | None, rotatable: bool
    ) -> viser.SceneNodeHandle:
        """The goal gizmo (a plain frame without gizmos) with the goal frame's axes below.

        Args:
            position: (d,) goal position [m].
            wxyz: (4,) goal orientation, or None (drawn with the world's axes).
            rotatable: The goal has an orientation, so the gizmo may turn it.
        """
        wxyz = (1.0, 0.0, 0.0, 0.0) if wxyz is None else wxyz
        if self.with_gizmos:
            self.goal = self.scene.add_transform_controls(
                "/goal", scale=self.gizmo_scale, active_axes=self._active_axes(),
                disable_rotations=not rotatable or self.planar, position=lift(position),
                wxyz=wxyz,
            )
            self._track_drag(self.goal)
        else:
            self.goal = self.scene.add_frame("/goal", show_axes=False, position=lift(position),
                                             wxyz=wxyz)
        self.scene.add_frame("/goal/frame", axes_length=0.5 * self.gizmo_scale,
                             axes_radius=0.01 * self.gizmo_scale + 0.002)
        return self.goal

    def add_zones(self, obstacles: list[Shape], rho0: float, rho1: float) -> None:
        """Translucent shells at rho0 and rho1 around spheres and capsules, hidden at first."""
        for k, s in enumerate(obstacles):
            if k not in self.gizmos:
                continue
            for label, rho in (("rho0", rho0), ("rho1", rho1)):
                if rho <= 0:
                    continue
                name = f"/obstacles/{k}/{label}"
                color = ZONE_COLORS[label]
                if isinstance(s, Sphere):
                    h = self.scene.add_icosphere(name, radius=s.radius + rho, color=color,
                                                 opacity=0.2, subdivisions=3, visible=False)
                elif isinstance(s, Capsule):
                    v, f = capsule_mesh(0.5 * s.length, s.radius + rho)
                    h = self.scene.add_mesh_simple(name, v, f, color=color, opacity=0.2,
                                                   wxyz=capsule_pose(s)[0], visible=False)
                else:
                    continue
                self.zones.append(h)

    def show_zones(self, visible: bool) -> None:
        """Show or hide the rho0 and rho1 shells."""
        for h in self.zones:
            h.visible = visible

    def set_links(self, links: list[Capsule]) -> None:
        """Move the link meshes to the capsules of a new configuration."""
        for h, c in zip(self.links, links, strict=True):
            h.wxyz, h.position = capsule_pose(c)

    def set_obstacles(self, references: np.ndarray) -> None:
        """Move each obstacle gizmo to its reference point, unless a client holds it.

        Args:
            references: (M, d) reference points [m]; NaN rows (fixed obstacles) ignored.
        """
        for k, gizmo in self.gizmos.items():
            if gizmo.name in self.dragging:
                continue
            p = lift(references[k])
            if np.all(np.isfinite(p)) and not np.allclose(p, gizmo.position, atol=1e-6):
                gizmo.position = p

    def set_goal(self, position: np.ndarray) -> None:
        """Move the goal gizmo, unless a client holds it."""
        if self.goal is not None and self.goal.name not in self.dragging:
            p = lift(position)
            if not np.allclose(p, self.goal.position, atol=1e-6):
                self.goal.position = p

    def set_path(self, points: np.ndarray | None) -> None:
        """Draw an end-effector path (K, d) [m] as a spline; None removes it."""
        if self.path is not None:
            self.path.remove()
            self.path = None
        if points is None or len(points) < 2:
            return
        pts = lift(np.asarray(points))
        if len(pts) > 400:  # a spline of a few hundred knots draws the same
            pts = pts[np.linspace(0, len(pts) - 1, 400).round().astype(int)]
        self.path = self.scene.add_spline_catmull_rom(
            "/path", pts, color=PATH_COLOR, thickness=0.006, thickness_units="world"
        )


def on_move(
    gizmo: viser.TransformControlsHandle, handler: Callable[[np.ndarray, np.ndarray], None]
) -> None:
    """Call ``handler(position (3,), wxyz (4,))`` whenever a client moves ``gizmo``."""

    @gizmo.on_update
    def _(event: viser.TransformControlsEvent) -> None:
        handler(np.array(gizmo.position, dtype=float), np.array(gizmo.wxyz, dtype=float))


__all__ = ["OBSTACLE_COLOR", "ROBOT_COLOR", "SceneDrawer", "on_move", "quat_z_to"]
