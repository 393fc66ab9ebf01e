"""Packing a world's obstacle groups into the kernels' table (:mod:`newtonapf.kernels.layout`).

:class:`ObstaclePacker` builds the hull table once (a mesh's hull never changes) and
rewrites the rows from the groups' current poses on every :meth:`ObstaclePacker.rows`
call, which is all that moving (or, later, rotating) an obstacle needs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from newtonapf.kernels import layout as lay


def edge_directions(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(E, 3) unit directions of a triangulated hull's edges, one per parallel class.

    Args:
        points: (V, 3) vertices [m].
        triangles: (T, 3) vertex indices.
    """
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    pairs = np.concatenate((tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]))
    pairs = np.unique(np.sort(pairs, axis=1), axis=0)
    u = points[pairs[:, 1]] - points[pairs[:, 0]]
    n = np.linalg.norm(u, axis=1)
    u = u[n > 0] / n[n > 0, None]
    # One sign per line: the first non-zero component positive.
    first = np.argmax(np.abs(u) > 1e-12, axis=1)
    u *= np.sign(u[np.arange(u.shape[0]), first])[:, None]
    keep: list[np.ndarray] = []
    for e in u:
        if all(abs(float(e @ k)) < 1.0 - 1e-12 for k in keep):
            keep.append(e)
    return np.array(keep).reshape(-1, 3)


class ObstaclePacker:
    """The packed table of a world's obstacle groups.

    Args:
        groups: The world's obstacle groups (kinds :class:`Spheres`, :class:`Capsules`,
            :class:`HalfSpaces`, :class:`Boxes`, :class:`Meshes`, :class:`Points`); the
            same list, in the same order, is given to :meth:`rows` afterwards.
        cell: A point cloud's grid cell size [m] (:mod:`newtonapf.kernels.cloud`): the
            problem's pair reach.

    Attributes:
        hull: (K, 4) the hull table (at least one row).
    """

    def __init__(self, groups: Sequence[Any], cell: float = 0.1) -> None:
        from newtonapf.geometry.coal_obstacles import Boxes, Capsules, Meshes
        from newtonapf.geometry.obstacles import Spheres
        from newtonapf.geometry.points import Points
        from newtonapf.kernels.cloud import pack_cloud

        rows: list[np.ndarray] = [np.zeros((1, 4))]
        start = 1
        blocks = []
        for g in groups:
            block = np.zeros((g.count, lay.WIDTH))
            if type(g) is Spheres:
                block[:, lay.KIND] = lay.SPHERE
                block[:, lay.R_SPHERE] = g.radii
            elif type(g) is Capsules:
                block[:, lay.KIND] = lay.CAPSULE
                block[:, lay.R_CAPSULE] = g.radii
            elif type(g) is Boxes:
                block[:, lay.KIND] = lay.BOX
                block[:, lay.Q:lay.Q + 3] = g.half_extents
            elif type(g) is Meshes:
                block[:, lay.KIND] = lay.MESH
                for k, (pts, normals, offsets, tris) in enumerate(g.hulls):
                    edges = edge_directions(pts, tris)
                    parts = (np.column_stack((pts, np.zeros(len(pts)))),
                             np.column_stack((normals, offsets)),
                             np.column_stack((edges, np.zeros(len(edges)))))
                    for b, part in enumerate(parts):
                        block[k, lay.VERTS + 2 * b] = start
                        block[k, lay.VERTS + 2 * b + 1] = part.shape[0]
                        rows.append(part)
                        start += part.shape[0]
            elif type(g) is Points:  # world-frame points: packed whole, once per cloud
                parts = pack_cloud(g.points, g.radius, max(cell, 1e-3), start, block[0])
                rows.extend(parts)
                start += sum(part.shape[0] for part in parts)
            else:  # a half-space cannot move: packed once
                block[:, lay.KIND] = lay.HALFSPACE
                block[:, lay.P:lay.P + 3] = g.normals
                block[:, lay.OFFSET] = g.offsets
            blocks.append(block)
        self.hull = np.ascontiguousarray(np.concatenate(rows), dtype=float)
        self._template = (np.concatenate(blocks) if blocks else np.zeros((0, lay.WIDTH)))

    def rows(self, groups: Sequence[Any], sweeps: np.ndarray | None = None,
             allowed: np.ndarray | None = None) -> np.ndarray:
        """(M, :data:`~newtonapf.kernels.layout.WIDTH`) the obstacles as they stand now.

        A fresh array (an evaluation in another thread may still read the last one).

        Args:
            groups: The groups given to the constructor, in the same order.
            sweeps: (M, 3) per obstacle the translation sweep [m] (see
                :func:`newtonapf.kernels.obstacles.obstacle_distance`); zero when None.
            allowed: (L, M) the allowed link/obstacle pairs; when any is, the table gets
                L more columns (see :data:`~newtonapf.kernels.layout.ALLOWED`).
        """
        from newtonapf.geometry.coal_obstacles import Boxes, Capsules, Meshes
        from newtonapf.geometry.obstacles import Spheres

        out = self._template.copy()
        o = 0
        for g in groups:
            rows = slice(o, o + g.count)
            o += g.count
            kind = type(g)
            if kind is Spheres:
                out[rows, lay.P:lay.P + 3] = g.centers
            elif kind is Capsules:
                out[rows, lay.P:lay.P + 3] = g.starts
                out[rows, lay.Q:lay.Q + 3] = g.ends
            elif kind is Boxes or kind is Meshes:
                out[rows, lay.P:lay.P + 3] = g.centers if kind is Boxes else g.positions
                out[rows, lay.ROT:lay.ROT + 9] = np.asarray(g.rotations).reshape(-1, 9)
                centres, radii = g.bounding_spheres()
                out[rows, lay.BSC:lay.BSC + 3] = centres
                out[rows, lay.BSR] = radii
                out[rows, lay.MARGIN] = g.exact_margin
        if sweeps is not None:
            out[:, lay.SWEEP:lay.SWEEP + 3] = sweeps
        if allowed is not None and np.any(allowed):
            out = np.ascontiguousarray(np.hstack((out, np.asarray(allowed, dtype=float).T)))
        return out
