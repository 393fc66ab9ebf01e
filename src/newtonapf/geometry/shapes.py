"""Shapes for drawing: one geometry description shared by every drawer.

An obstacle set (:meth:`~newtonapf.geometry.obstacles.ObstacleSet.shapes`) and a robot
(:meth:`~newtonapf.kinematics.base.Robot.link_shapes`) describe their geometry with these
small frozen records, so the 3-D viewer, the plots and any exporter share one
description instead of each switching on obstacle types.

Points are in the world frame, ``d = 2`` (planar scenes, in the z = 0 plane) or 3. Every
array is a read-only copy: a shape is a snapshot and never follows the object it came
from.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np


def _frozen(x: np.ndarray | float) -> np.ndarray:
    a = np.array(x, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Sphere:
    """A ball (a disc in 2-D).

    Attributes:
        center: (d,) world centre [m].
        radius: Radius [m], >= 0.
    """

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _frozen(self.center))
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True)
class Capsule:
    """All points within ``radius`` of the segment from ``a`` to ``b``.

    Attributes:
        a: (d,) world start of the axis [m].
        b: (d,) world end of the axis [m].
        radius: Radius [m], >= 0.
    """

    a: np.ndarray
    b: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _frozen(self.a))
        object.__setattr__(self, "b", _frozen(self.b))
        object.__setattr__(self, "radius", float(self.radius))

    @property
    def length(self) -> float:
        """Length of the axis [m]."""
        return float(np.linalg.norm(self.b - self.a))


@dataclass(frozen=True)
class Box:
    """A solid oriented box.

    Attributes:
        center: (3,) world centre [m].
        half_extents: (3,) half side lengths along the box's own axes [m].
        rotation: (3, 3) ``R_world_box``; its columns are the box axes in the world.
    """

    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        for name in ("center", "half_extents", "rotation"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True)
class HalfSpace:
    """The solid ``{x : normal . x <= offset}``; its boundary plane is what is drawn.

    Attributes:
        normal: (3,) unit outward normal (pointing out of the solid).
        offset: Offset of the boundary plane along the normal [m].
    """

    normal: np.ndarray
    offset: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", _frozen(self.normal))
        object.__setattr__(self, "offset", float(self.offset))

    @property
    def point(self) -> np.ndarray:
        """(3,) the point of the boundary plane nearest the origin [m]."""
        return self.offset * self.normal


@dataclass(frozen=True)
class Mesh:
    """A mesh file placed in the world (the engine measures its convex hull).

    Attributes:
        file: Path of the mesh file.
        position: (3,) world position of the mesh's frame [m].
        rotation: (3, 3) ``R_world_mesh``.
        scale: (3,) scale applied to the file's coordinates, per axis.
    """

    file: str
    position: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "file", os.fspath(self.file))
        for name in ("position", "rotation", "scale"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True)
class PointCloud:
    """A point cloud: N balls of one radius (a sensor's obstacle, one obstacle in all).

    Attributes:
        points: (N, d) world centres [m] (N may be 0).
        radius: Radius of every point [m], > 0.
    """

    points: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _frozen(self.points))
        object.__setattr__(self, "radius", float(self.radius))


Shape = Sphere | Capsule | Box | HalfSpace | Mesh | PointCloud
"""Any drawable shape."""

__all__ = ["Box", "Capsule", "HalfSpace", "Mesh", "PointCloud", "Shape", "Sphere"]
