"""Attachments: tools and held objects rigid with a robot frame, added without the URDF.

An :class:`Attachment` is a shape (a :class:`~newtonapf.geometry.shapes.Sphere`,
:class:`~newtonapf.geometry.shapes.Capsule` or :class:`~newtonapf.geometry.shapes.Box`)
whose coordinates are in an object frame, placed at ``T_frame_object`` in a robot
frame. A spatial robot (:meth:`~newtonapf.kinematics.pinocchio_robot.PinocchioRobot.attach`)
turns it into one more link capsule on the frame's parent joint: a sphere or a capsule
exactly, a box conservatively, as the URDF's boxes are, by an enclosing capsule: along
its longest side, radius ``sqrt(h2^2 + h3^2)`` for half sides ``h1 >= h2 >= h3``,
reaching that radius beyond each end face (:meth:`Attachment.capsule`). This module
checks the inputs and gives the capsule in the robot frame; it needs neither pinocchio
nor coal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.shapes import Box, Capsule, Sphere

KEY = "Robot.attach"
"""The dotted key of :meth:`Robot.attach`'s arguments in messages (the scene loader
renames it to ``robot.attached[k]``)."""

Shape = Sphere | Capsule | Box


@dataclass(frozen=True)
class Attachment:
    """A shape rigidly attached to a robot frame.

    Attributes:
        name: The capsule's name: in :attr:`Robot.link_names`, in min-clearance reports,
            and what ``[[allowed]]`` link globs and ``allowed_collisions`` match.
        frame: The robot frame it is rigid with (a body or operational frame).
        shape: The shape, its coordinates in the object frame [m].
        T_frame_object: (4, 4) pose of the object frame in ``frame`` (read-only).
    """

    name: str
    frame: str
    shape: Shape
    T_frame_object: np.ndarray

    def capsule(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The capsule in the frame ``frame``: ``(a, b, radius)``, (3,), (3,) [m], [m].

        A sphere is a capsule of zero length and a capsule is itself. A box of half
        sides ``h`` is covered by the capsule along its longest side (the first of equal
        ones): the segment joins the centres of the two end faces, and the radius
        ``sqrt(|h|^2 - h_max^2)`` reaches every edge along that side, so the cover holds
        the box and reaches that radius beyond each end face.
        """
        rot, tr = self.T_frame_object[:3, :3], self.T_frame_object[:3, 3]
        s = self.shape
        if isinstance(s, Sphere):
            a, b, r = s.center, s.center, s.radius
        elif isinstance(s, Capsule):
            a, b, r = s.a, s.b, s.radius
        else:
            h = s.half_extents
            k = int(np.argmax(h))
            axis = h[k] * s.rotation[:, k]
            a, b = s.center - axis, s.center + axis
            r = math.sqrt(max(float(h @ h) - float(h[k]) ** 2, 0.0))
            r += 1e-9 * max(1.0, r)  # a hair of slack: the cover never smaller than the box
        return rot @ a + tr, rot @ b + tr, float(r)


def _finite(x: Any, shape: tuple[int, ...], key: str, unit: str = "") -> np.ndarray:
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(key, f"must be numbers of shape {shape}, got {x!r}") from None
    if a.shape != shape:
        raise InputError(key, f"must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        u = f" [{unit}]" if unit else ""
        raise InputError(key, f"must be finite{u}, got {a.tolist()}")
    return a


def _rotation(r: np.ndarray, key: str) -> None:
    if not (np.allclose(r.T @ r, np.eye(3), atol=1e-6) and np.linalg.det(r) > 0):
        raise InputError(key, "must be a rotation matrix (orthonormal, det +1)")


def check_shape(shape: Any, key: str = f"{KEY}.shape") -> Shape:
    """``shape`` checked: a sphere or capsule of radius > 0, or a box of sides > 0.

    Raises:
        InputError: Naming ``key`` and the offending attribute, with the value given.
    """
    if isinstance(shape, Sphere):
        _finite(shape.center, (3,), f"{key}.center", "m")
        _radius(shape.radius, key)
    elif isinstance(shape, Capsule):
        _finite(shape.a, (3,), f"{key}.a", "m")
        _finite(shape.b, (3,), f"{key}.b", "m")
        _radius(shape.radius, key)
    elif isinstance(shape, Box):
        _finite(shape.center, (3,), f"{key}.center", "m")
        half = _finite(shape.half_extents, (3,), f"{key}.half_extents", "m")
        if not np.all(half > 0):
            raise InputError(f"{key}.half_extents", f"must be > 0 [m], got {half.tolist()}")
        _rotation(_finite(shape.rotation, (3, 3), f"{key}.rotation"), f"{key}.rotation")
    else:
        raise InputError(key, "must be a Sphere, Capsule or Box (newtonapf.geometry.shapes), "
                         f"got {type(shape).__name__}")
    return shape


def _radius(r: float, key: str) -> None:
    if not (math.isfinite(r) and r > 0):
        raise InputError(f"{key}.radius", f"must be finite and > 0 [m], got {r}")


def check_pose(pose: Any, key: str = f"{KEY}.pose") -> np.ndarray:
    """``pose`` as a read-only (4, 4) rigid transform; None is the identity.

    Accepts a (4, 4) homogeneous matrix or anything with a ``homogeneous`` attribute
    (a ``pinocchio.SE3``).

    Raises:
        InputError: On a matrix that is not finite, not (4, 4), not a rotation with a
            translation, or whose last row is not ``[0, 0, 0, 1]``.
    """
    if pose is None:
        t = np.eye(4)
    else:
        t = _finite(getattr(pose, "homogeneous", pose), (4, 4), key).copy()
    if not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0], atol=1e-12):
        raise InputError(key, f"last row must be [0, 0, 0, 1], got {t[3].tolist()}")
    _rotation(t[:3, :3], key)
    t[3] = [0.0, 0.0, 0.0, 1.0]
    t.setflags(write=False)
    return t


def pose_from(position: Any, R_frame_object: Any) -> np.ndarray:
    """(4, 4) transform of a (3,) position [m] and a (3, 3) rotation."""
    t = np.eye(4)
    t[:3, :3] = R_frame_object
    t[:3, 3] = position
    return t


__all__ = ["KEY", "Attachment", "Shape", "check_pose", "check_shape", "pose_from"]
