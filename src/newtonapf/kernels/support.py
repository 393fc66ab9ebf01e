"""Support functions of the obstacles' convex cores, swept, and the directions of their faces.

Every obstacle of :mod:`newtonapf.kernels.layout` except a half-space is a convex
polytope ``core`` (a point, a segment, a box, a convex hull) inflated by a radius (the
sphere's or capsule's; 0 for boxes and meshes). The support of the core along ``r`` is
its point farthest along r; sweeping the obstacle along the segment ``[0, delta]`` (its
Minkowski sum with that segment) adds ``delta`` when ``r . delta > 0``. Everything the
convex distance (:mod:`newtonapf.kernels.gjk`) needs of a shape is here: one more shape
is one more branch of :func:`core_support` and :func:`face_direction`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from newtonapf.kernels.layout import (
    BOX,
    CAPSULE,
    EDGES,
    MESH,
    NEDGES,
    NPLANES,
    NVERTS,
    PLANES,
    ROT,
    SWEEP,
    VERTS,
    P,
    Q,
)


@njit(cache=True, nogil=True)
def core_support(obst, hull, o, rx, ry, rz):
    """World point [m] of obstacle o's swept core farthest along ``r`` (3 scalars).

    Ties go to the first vertex (box: the + side), which GJK does not mind.
    """
    kind = int(obst[o, 0])
    x, y, z = obst[o, P], obst[o, P + 1], obst[o, P + 2]
    if kind == CAPSULE:
        if ((obst[o, Q] - x) * rx + (obst[o, Q + 1] - y) * ry + (obst[o, Q + 2] - z) * rz
                > 0.0):
            x, y, z = obst[o, Q], obst[o, Q + 1], obst[o, Q + 2]
    elif kind == BOX:
        for k in range(3):
            cx, cy, cz = obst[o, ROT + k], obst[o, ROT + 3 + k], obst[o, ROT + 6 + k]
            h = obst[o, Q + k] if cx * rx + cy * ry + cz * rz >= 0.0 else -obst[o, Q + k]
            x += h * cx
            y += h * cy
            z += h * cz
    elif kind == MESH:
        lx = obst[o, ROT] * rx + obst[o, ROT + 3] * ry + obst[o, ROT + 6] * rz
        ly = obst[o, ROT + 1] * rx + obst[o, ROT + 4] * ry + obst[o, ROT + 7] * rz
        lz = obst[o, ROT + 2] * rx + obst[o, ROT + 5] * ry + obst[o, ROT + 8] * rz
        v0 = int(obst[o, VERTS])
        best = v0
        top = -np.inf
        for v in range(v0, v0 + int(obst[o, NVERTS])):
            s = hull[v, 0] * lx + hull[v, 1] * ly + hull[v, 2] * lz
            if s > top:
                top = s
                best = v
        vx, vy, vz = hull[best, 0], hull[best, 1], hull[best, 2]
        x += obst[o, ROT] * vx + obst[o, ROT + 1] * vy + obst[o, ROT + 2] * vz
        y += obst[o, ROT + 3] * vx + obst[o, ROT + 4] * vy + obst[o, ROT + 5] * vz
        z += obst[o, ROT + 6] * vx + obst[o, ROT + 7] * vy + obst[o, ROT + 8] * vz
    dx, dy, dz = obst[o, SWEEP], obst[o, SWEEP + 1], obst[o, SWEEP + 2]
    if dx * rx + dy * ry + dz * rz > 0.0:
        x += dx
        y += dy
        z += dz
    return x, y, z


@njit(cache=True, nogil=True)
def count_directions(obst, o):
    """(faces, edges): how many facet normals and edge directions obstacle o's core has.

    A sphere's core (a point) has none, a capsule's (a segment) one edge, a box three
    of each; a mesh's come from its hull. The sweep adds no face of its own here: the
    caller crosses it with the edges (:mod:`newtonapf.kernels.gjk`).
    """
    kind = int(obst[o, 0])
    if kind == BOX:
        return 3, 3
    if kind == MESH:
        return int(obst[o, NPLANES]), int(obst[o, NEDGES])
    if kind == CAPSULE:
        return 0, 1
    return 0, 0


@njit(cache=True, nogil=True)
def face_direction(obst, hull, o, k, edge):
    """World unit facet normal (``edge`` False) or edge direction k of obstacle o's core."""
    kind = int(obst[o, 0])
    if kind == BOX:
        return obst[o, ROT + k], obst[o, ROT + 3 + k], obst[o, ROT + 6 + k]
    if kind == CAPSULE:
        ux = obst[o, Q] - obst[o, P]
        uy = obst[o, Q + 1] - obst[o, P + 1]
        uz = obst[o, Q + 2] - obst[o, P + 2]
        n = np.sqrt(ux * ux + uy * uy + uz * uz)
        n = max(n, 1e-300)
        return ux / n, uy / n, uz / n
    row = int(obst[o, EDGES if edge else PLANES]) + k
    vx, vy, vz = hull[row, 0], hull[row, 1], hull[row, 2]
    return (obst[o, ROT] * vx + obst[o, ROT + 1] * vy + obst[o, ROT + 2] * vz,
            obst[o, ROT + 3] * vx + obst[o, ROT + 4] * vy + obst[o, ROT + 5] * vz,
            obst[o, ROT + 6] * vx + obst[o, ROT + 7] * vy + obst[o, ROT + 8] * vz)


@njit(cache=True, nogil=True)
def is_swept(obst, o) -> bool:
    """Whether obstacle o has a non-zero translation sweep."""
    return obst[o, SWEEP] != 0.0 or obst[o, SWEEP + 1] != 0.0 or obst[o, SWEEP + 2] != 0.0


@njit(cache=True, nogil=True)
def has_interior(obst, o) -> bool:
    """Whether the core minus a segment can contain a ball (so a penetration depth exists).

    A point or segment core, unswept, gives a flat Minkowski difference with a
    segment: the cores then touch at distance 0 and never overlap.
    """
    kind = int(obst[o, 0])
    if kind == BOX or kind == MESH:
        return True
    if kind == CAPSULE:
        return is_swept(obst, o)
    return False

