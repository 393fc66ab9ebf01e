"""Run-time edits of one obstacle inside its group: remove it, resize it, rotate it.

What :meth:`newtonapf.geometry.proximity.World.remove`, ``set_radius``, ``set_size`` and
``set_rotation`` do to the group that holds the obstacle (a sensor's view of the scene
changes between ticks). Each edit keeps the group's own invariants (a box's coal shape,
its bounding sphere) and refuses a value its constructor would refuse.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.obstacles import ObstacleSet, Spheres
from newtonapf.geometry.points import Points, check_radius


def _coal_kinds() -> tuple[type, ...]:
    try:
        from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces
    except ImportError:  # the spatial extra is not installed: spheres only
        return ()
    return Boxes, Capsules, HalfSpaces


def without(group: ObstacleSet, k: int) -> ObstacleSet | None:
    """The group without its obstacle ``k``; None when that was its only one.

    Raises:
        InputError: For a group kind that cannot drop one member (meshes).
    """
    if group.count == 1:
        return None
    keep = np.arange(group.count) != k
    if type(group) is Spheres:
        return Spheres(group.centers[keep], group.radii[keep])
    kinds = _coal_kinds()
    if kinds:
        boxes, capsules, halfspaces = kinds
        if type(group) is boxes:
            return boxes(group.centers[keep], group.half_extents[keep], group.rotations[keep],
                         group.exact_margin)
        if type(group) is capsules:
            return capsules(group.starts[keep], group.ends[keep], group.radii[keep])
        if type(group) is halfspaces:
            return halfspaces(group.normals[keep], group.offsets[keep])
    raise InputError("World.remove", f"cannot remove one obstacle of a {type(group).__name__} "
                     "group of several; build the world with one group per obstacle")


def set_radius(group: ObstacleSet, k: int, radius: float) -> None:
    """Obstacle ``k``'s radius [m] (a sphere, circle or capsule).

    Raises:
        InputError: On another kind, or a radius not finite and >= 0.
    """
    r = float(radius)
    if not (np.isfinite(r) and r >= 0.0):
        raise InputError("World.set_radius", f"must be finite and >= 0 [m], got {radius!r}")
    kinds = _coal_kinds()
    if type(group) is Spheres or (kinds and type(group) is kinds[1]):
        group.radii[k] = r
        return
    if type(group) is Points:
        group.radius = check_radius(radius, "World.set_radius")
        return
    raise InputError("World.set_radius", f"a {type(group).__name__} obstacle has no radius; "
                     "valid kinds: Spheres, Capsules, Points (set_size for a box)")


def set_size(group: ObstacleSet, k: int, size: Any) -> None:
    """Box ``k``'s FULL side lengths (3,) [m], along its own axes.

    Raises:
        InputError: On another kind, or sides not 3 finite numbers > 0.
    """
    kinds = _coal_kinds()
    if not (kinds and type(group) is kinds[0]):
        raise InputError("World.set_size", f"a {type(group).__name__} obstacle has no size; "
                         "valid kinds: Boxes (set_radius for spheres and capsules)")
    s = np.asarray(size, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError("World.set_size", f"must be 3 finite side lengths > 0 [m], got {size!r}")
    group.half_extents[k] = 0.5 * s
    group._setup()  # the coal shape and the bounding sphere follow


def _rotation(rotation: Any) -> np.ndarray:
    r = np.asarray(rotation, dtype=float)
    if (r.shape != (3, 3) or not np.all(np.isfinite(r))
            or not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0):
        raise InputError("World.set_rotation", "must be a (3, 3) rotation matrix "
                         "(orthonormal, det +1)")
    return r


def set_rotation(group: ObstacleSet, k: int, rotation: Any) -> None:
    """Obstacle ``k``'s orientation ``R_world_obstacle`` (3, 3), about its reference point.

    A box turns about its centre; a capsule's axis becomes the rotation's z axis, about
    the axis midpoint, its length kept.

    Raises:
        InputError: On a kind that cannot turn (spheres, half-spaces) or not a rotation.
    """
    r = _rotation(rotation)
    kinds = _coal_kinds()
    if kinds and type(group) is kinds[0]:
        group.rotations[k] = r
        group._setup()
        return
    if kinds and type(group) is kinds[1]:
        mid = 0.5 * (group.starts[k] + group.ends[k])
        half = 0.5 * float(np.linalg.norm(group.ends[k] - group.starts[k]))
        group.starts[k] = mid - half * r[:, 2]
        group.ends[k] = mid + half * r[:, 2]
        return
    raise InputError("World.set_rotation", f"a {type(group).__name__} obstacle cannot turn; "
                     "valid kinds: Boxes, Capsules")
