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
    """The packed table of a list of obstacle groups.

    Args:
        groups: The world's obstacle groups (kinds :class:`Spheres`, :class:`Capsules`,
            :class:`HalfSpaces`, :class:`Boxes`, :class:`Meshes`).

    Attributes:
        hull: (K, 4) the hull table (at least one row).
    """

    def __init__(self, groups: Sequence[Any]) -> None:
        from newtonapf.geometry.coal_obstacles import Meshes

        rows: list[np.ndarray] = [np.zeros((1, 4))]
        start = 1
        self._hull_cols: dict[int, np.ndarray] = {}
        for g in groups:
            if type(g) is not Meshes:
                continue
            cols = np.zeros((g.count, 6))
            for k, (pts, normals, offsets, tris) in enumerate(g.hulls):
                edges = edge_directions(pts, tris)
                blocks = (np.column_stack((pts, np.zeros(len(pts)))),
                          np.column_stack((normals, offsets)),
                          np.column_stack((edges, np.zeros(len(edges)))))
                for b, block in enumerate(blocks):
                    cols[k, 2 * b] = start
                    cols[k, 2 * b + 1] = block.shape[0]
                    rows.append(block)
                    start += block.shape[0]
            self._hull_cols[id(g)] = cols
        self.hull = np.ascontiguousarray(np.concatenate(rows), dtype=float)

    def rows(self, groups: Sequence[Any]) -> np.ndarray:
        """(M, :data:`~newtonapf.kernels.layout.WIDTH`) the obstacles as they stand now."""
        from newtonapf.geometry.coal_obstacles import Boxes, Capsules, Meshes
        from newtonapf.geometry.obstacles import Spheres

        blocks = []
        for g in groups:
            block = np.zeros((g.count, lay.WIDTH))
            if type(g) is Spheres:
                block[:, lay.KIND] = lay.SPHERE
                block[:, lay.P:lay.P + 3] = g.centers
                block[:, lay.R_SPHERE] = g.radii
            elif type(g) is Capsules:
                block[:, lay.KIND] = lay.CAPSULE
                block[:, lay.P:lay.P + 3] = g.starts
                block[:, lay.Q:lay.Q + 3] = g.ends
                block[:, lay.R_CAPSULE] = g.radii
            elif type(g) is Boxes or type(g) is Meshes:
                box = type(g) is Boxes
                block[:, lay.KIND] = lay.BOX if box else lay.MESH
                block[:, lay.P:lay.P + 3] = g.centers if box else g.positions
                if box:
                    block[:, lay.Q:lay.Q + 3] = g.half_extents
                else:
                    block[:, lay.VERTS:lay.NEDGES + 1] = self._hull_cols[id(g)]
                block[:, lay.ROT:lay.ROT + 9] = np.asarray(g.rotations).reshape(-1, 9)
                centres, radii = g.bounding_spheres()
                block[:, lay.BSC:lay.BSC + 3] = centres
                block[:, lay.BSR] = radii
                block[:, lay.MARGIN] = g.exact_margin
            else:
                block[:, lay.KIND] = lay.HALFSPACE
                block[:, lay.P:lay.P + 3] = g.normals
                block[:, lay.OFFSET] = g.offsets
            blocks.append(block)
        if not blocks:
            return np.zeros((0, lay.WIDTH))
        return np.ascontiguousarray(np.concatenate(blocks), dtype=float)
