"""From shapes to what viser draws: 3-D points, triangle meshes, poses, a camera.

Planar scenes are lifted into the plane z = 0. Quaternions are (w, x, y, z), viser's
order; every pose is ``T_world_node``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Mesh, Shape, Sphere


def lift(p: np.ndarray) -> np.ndarray:
    """(..., 2) or (..., 3) points as (..., 3) [m]: planar points get z = 0."""
    p = np.asarray(p, dtype=float)
    if p.shape[-1] == 3:
        return p
    return np.concatenate((p, np.zeros((*p.shape[:-1], 1))), axis=-1)


def quat_z_to(u: np.ndarray) -> np.ndarray:
    """(4,) wxyz of the shortest rotation taking +z to the direction ``u`` (3,)."""
    n = float(np.linalg.norm(u))
    if n == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    u = np.asarray(u, dtype=float) / n
    w = 1.0 + u[2]
    if w < 1e-12:  # u = -z: half a turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.array([w, -u[1], u[0], 0.0])  # (1 + z.u, z x u)
    return q / np.linalg.norm(q)


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """(4,) wxyz of a (3, 3) rotation matrix (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q) * (1.0 if q[0] >= 0 else -1.0)


def capsule_mesh(
    half_length: float, radius: float, segments: int = 24, rings: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """A closed capsule around the z axis, centred at the origin.

    Args:
        half_length: Half the length of the axis [m].
        radius: Radius [m].
        segments: Vertices around the axis.
        rings: Latitude steps per hemisphere.

    Returns:
        vertices: (V, 3) [m]; faces: (F, 3) vertex indices, counter-clockwise seen from
        outside.
    """
    theta = np.linspace(0.0, 0.5 * np.pi, rings + 1)
    top = np.stack((half_length + radius * np.cos(theta), radius * np.sin(theta)), axis=1)
    bottom = np.stack((-half_length - radius * np.sin(theta), radius * np.cos(theta)), axis=1)
    profile = np.concatenate((top, bottom))  # (z, distance from the axis), top to bottom
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    verts = np.stack(
        (
            profile[:, 1:2] * np.cos(phi)[None, :],
            profile[:, 1:2] * np.sin(phi)[None, :],
            np.broadcast_to(profile[:, :1], (profile.shape[0], segments)),
        ),
        axis=2,
    ).reshape(-1, 3)
    faces = []
    for i in range(profile.shape[0] - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces.append((a, c, d))
            faces.append((a, d, b))
    return verts, np.array(faces, dtype=np.uint32)


def capsule_pose(c: Capsule) -> tuple[np.ndarray, np.ndarray]:
    """(wxyz (4,), position (3,) [m]) placing :func:`capsule_mesh` on capsule ``c``."""
    a, b = lift(c.a), lift(c.b)
    return quat_z_to(b - a), 0.5 * (a + b)


def plane_frame(normal: np.ndarray) -> np.ndarray:
    """(3, 3) a rotation whose third column is the unit ``normal``."""
    n = np.asarray(normal, dtype=float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, n)
    x /= np.linalg.norm(x)
    return np.stack((x, np.cross(n, x), n), axis=1)


@dataclass(frozen=True)
class Bounds:
    """An axis-aligned box holding what is drawn.

    Attributes:
        lower: (3,) lower corner [m].
        upper: (3,) upper corner [m].
    """

    lower: np.ndarray
    upper: np.ndarray

    @property
    def center(self) -> np.ndarray:
        """(3,) [m]."""
        return 0.5 * (self.lower + self.upper)

    @property
    def size(self) -> float:
        """Length of the diagonal [m], at least 0.5."""
        return max(float(np.linalg.norm(self.upper - self.lower)), 0.5)


def bounds(shapes: list[Shape]) -> Bounds:
    """The bounds of every shape but half-spaces and meshes (unbounded or unread)."""
    pts = []
    for s in shapes:
        if isinstance(s, Sphere):
            c = lift(s.center)
            pts += [c - s.radius, c + s.radius]
        elif isinstance(s, Capsule):
            for p in (lift(s.a), lift(s.b)):
                pts += [p - s.radius, p + s.radius]
        elif isinstance(s, Box):
            ext = np.abs(s.rotation) @ s.half_extents
            pts += [s.center - ext, s.center + ext]
        elif isinstance(s, Mesh):
            pts.append(s.position)
    if not pts:
        return Bounds(-np.ones(3), np.ones(3))
    p = np.array(pts)
    return Bounds(p.min(axis=0), p.max(axis=0))


@dataclass(frozen=True)
class Camera:
    """Where the camera starts.

    Attributes:
        position: (3,) [m].
        look_at: (3,) [m].
        up: (3,) up direction.
    """

    position: np.ndarray
    look_at: np.ndarray
    up: np.ndarray


_VIEWS = (  # preferred viewing directions, from the target towards the camera
    (1.0, -1.2, 0.7), (1.0, 1.2, 0.7), (-1.0, -1.2, 0.7), (-1.0, 1.2, 0.7),
    (0.0, -1.0, 0.5), (1.0, 0.0, 0.5), (0.0, 1.0, 0.5), (-1.0, 0.0, 0.5),
)


def frame_camera(shapes: list[Shape], planar: bool, fov: float = np.deg2rad(50.0)) -> Camera:
    """A camera that frames ``shapes`` and stays outside every half-space.

    Planar scenes are seen from above (+z), with +y up on the screen.

    Args:
        shapes: Everything drawn (robot links and obstacles).
        planar: The scene lies in the plane z = 0.
        fov: Vertical field of view [rad].
    """
    box = bounds(shapes)
    target = box.center
    distance = 0.5 * box.size / np.tan(0.5 * fov) + 0.2
    if planar:
        return Camera(target + np.array([0.0, -1e-3, distance]), target, np.array([0.0, 0.0, 1.0]))
    walls = [s for s in shapes if isinstance(s, HalfSpace)]
    best, best_margin = np.array(_VIEWS[0]), -np.inf
    for v in _VIEWS:
        d = np.asarray(v) / np.linalg.norm(v)
        eye = target + distance * d
        margin = min((float(w.normal @ eye - w.offset) for w in walls), default=np.inf)
        if margin > 0:
            best = d
            break
        if margin > best_margin:
            best, best_margin = d, margin
    return Camera(target + distance * best, target, np.array([0.0, 0.0, 1.0]))
