"""The packed obstacle table of the spatial kernels: one row per obstacle, one hull table.

``obst`` (M, :data:`WIDTH`) holds, per obstacle, its kind in column :data:`KIND` and:

- :data:`SPHERE`: centre ``[P, P + 3)`` [m], radius ``R_SPHERE`` [m];
- :data:`CAPSULE`: axis ends ``[P, P + 3)`` and ``[Q, Q + 3)`` [m], radius ``R_CAPSULE``;
- :data:`HALFSPACE`: unit outward normal ``[P, P + 3)``, offset ``OFFSET`` [m]
  (the solid ``{x : n . x <= offset}``);
- :data:`BOX`: centre ``[P, P + 3)`` [m], half extents ``[Q, Q + 3)`` [m] along its own
  axes, ``R_world_box`` row-major ``[ROT, ROT + 9)``;
- :data:`MESH` (a convex hull): the mesh frame's position ``[P, P + 3)`` [m] and
  ``R_world_mesh`` ``[ROT, ROT + 9)``; its local vertices, facet planes and edge
  directions are rows of the hull table, at ``[start, start + count)`` given by
  ``VERTS``/``NVERTS``, ``PLANES``/``NPLANES``, ``EDGES``/``NEDGES``;
- :data:`POINTS` (a point cloud, ONE obstacle; :mod:`newtonapf.kernels.cloud`): the
  point radius ``R_SPHERE`` [m]; its uniform grid's min corner ``[P, P + 3)`` [m], cell
  counts per axis ``[GRID, GRID + 3)`` and cell size ``CELL`` [m]; its N world-frame
  points, sorted by cell, at hull rows ``[VERTS, VERTS + NVERTS)``; its ``NPLANES + 1``
  cell offsets (absolute hull rows, column 0; cell ``c = ix + nx (iy + ny iz)`` holds
  rows ``[off[c], off[c + 1])``) from hull row ``PLANES``. N = 0 is an empty cloud
  (distance +inf). The points have no velocity and no sweep.

Boxes, meshes and clouds also carry their bounding sphere (world centre ``[BSC, BSC + 3)``,
radius ``BSR`` [m]) and ``MARGIN``, the reference's ``exact_margin`` [m] (pairs whose
bounding-sphere bound is at or beyond ``max(reach, MARGIN)`` get that lower bound, as
:mod:`newtonapf.geometry.coal_obstacles` does). Every kind has a translation sweep
``[SWEEP, SWEEP + 3)`` [m], zero unless a caller sets it (see
:func:`newtonapf.kernels.obstacles.obstacle_distance`).

The pose is centre (or position) plus rotation, and the shape is in the obstacle's own
frame, so moving or rotating an obstacle only rewrites its row (a repack), never the
hull table. A new cloud (``World.update_points``) rebuilds the hull table.

Allowed pairs (:attr:`newtonapf.geometry.proximity.World.allowed`) ride in the table:
a table wider than :data:`WIDTH` has, per obstacle, one column per link capsule at
``[ALLOWED, ALLOWED + L)``, 1.0 where that link may touch the obstacle. The kernels then
give the pair an infinite distance, so no field, check or filter row sees it; a table of
:data:`WIDTH` columns allows nothing. The flags travel with the rows, so every copy of
the table (a translated one in the tick's check) keeps them.

``hull`` (K, 4): vertex rows ``(x, y, z, 0)`` in the mesh's frame [m], plane rows
``(nx, ny, nz, offset)`` (unit outward normal, ``n . x <= offset`` inside), edge rows
``(ux, uy, uz, 0)`` (unit edge directions, one per parallel class); a cloud's point rows
``(x, y, z, 0)`` in the world frame [m] and cell-offset rows ``(row, 0, 0, 0)``.
"""

from __future__ import annotations

SPHERE, CAPSULE, HALFSPACE, BOX, MESH, POINTS = 0, 1, 2, 3, 4, 5
"""Obstacle kinds (column :data:`KIND`)."""

KIND = 0
P = 1
Q = 4
R_SPHERE = 4
OFFSET = 4
R_CAPSULE = 7
ROT = 8
BSC = 17
BSR = 20
MARGIN = 21
VERTS, NVERTS, PLANES, NPLANES, EDGES, NEDGES = 22, 23, 24, 25, 26, 27
GRID = ROT
"""A cloud's cell counts (3 columns; it has no rotation)."""
CELL = ROT + 3
"""A cloud's cell size [m]."""
SWEEP = 28
WIDTH = 31
"""Columns of one obstacle row."""
ALLOWED = WIDTH
"""First allowed-pair column, when the table has them (see above)."""
