"""Obstacles in 3-D: boxes, capsules, half-spaces and meshes.

Every kind answers the :class:`~newtonapf.geometry.obstacles.ObstacleSet` questions with
the same conventions as :class:`~newtonapf.geometry.obstacles.Spheres`:

- ``point`` is the closest point on the link capsule's AXIS (its segment);
- ``other_point`` is the witness on the obstacle: the closest point of a capsule
  obstacle's axis, or of a box, mesh or half-space's SURFACE;
- ``rho = |point - other_point| - r_link (- r_obstacle for capsules)`` is the surface
  distance [m], and ``normal = (point - other_point) / |point - other_point|``;
- ``kappa`` is the curvature of the distance across the normal with the witness held
  fixed: ``1 / |point - other_point|`` when the witness is a point (a capsule's axis, or
  a vertex or edge of a box or mesh: the distance is then that to a fixed point), and 0
  when the nearest feature is a face (a box or mesh face, or a half-space: the distance
  is then that to a fixed plane). Along an edge the true curvature is 0 in the edge's
  direction; the point model over-states it there, which only adds damping.

Which backend computes what:

- :class:`Boxes` and :class:`Meshes` (their convex hulls) use coal's exact distance and
  nearest points, one call per link/obstacle pair that the broad phase keeps.
- :class:`Capsules` and :class:`HalfSpaces` have exact closed forms, computed for all
  pairs at once in numpy (segment/segment and segment/plane); the tests check them
  against coal.

Broad phase (boxes and meshes). Each link capsule is enclosed by the sphere about its
axis midpoint of radius ``half length + r``, each obstacle by a sphere; the difference
of centre distance and radii is a lower bound of the surface distance. Pairs whose bound
is at or beyond ``max(reach, exact_margin)`` are not given to coal, and their ``rho`` is
that LOWER BOUND, never an over-estimate, so they stay valid clearances for the
continuous safety check. All other pairs are exact.
"""

from __future__ import annotations

import os
from abc import abstractmethod
from collections.abc import Sequence

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.obstacles import ObstacleSet
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Mesh, Shape
from newtonapf.validation import array, one_or_n, real

try:
    import coal
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "newtonapf 3-D obstacles need coal: pip install 'newtonapf[spatial]'"
    ) from exc

_TINY = 1e-300


def _rotations(rotations: np.ndarray | None, m: int, field: str) -> np.ndarray:
    if rotations is None:
        return np.broadcast_to(np.eye(3), (m, 3, 3)).copy()
    r = array(rotations, field, finite=False)
    if r.shape == (3, 3):
        r = np.broadcast_to(r, (m, 3, 3)).copy()
    if r.shape != (m, 3, 3) or not np.all(np.isfinite(r)):
        raise InputError(field, f"must be {m} rotation matrices (3 x 3)")
    err = np.abs(np.einsum("mji,mjk->mik", r, r) - np.eye(3)).max() if m else 0.0
    if err > 1e-6 or np.any(np.linalg.det(r) < 0):
        raise InputError(field, "every rotation must be orthonormal with determinant +1")
    return r


def _points(x: np.ndarray, m: int | None, field: str) -> np.ndarray:
    x = np.atleast_2d(array(x, field, "m", finite=False))
    if x.ndim != 2 or x.shape[1] != 3 or (m is not None and x.shape[0] != m):
        want = "(M, 3)" if m is None else f"({m}, 3)"
        raise InputError(field, f"must have shape {want}, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError(field, "must be finite numbers [m]")
    return x


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (np.cross is slow on small inputs)."""
    return np.stack(
        (
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ),
        axis=1,
    )


def _frames_along(u: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations whose third column is the unit vector u[i] (n, 3)."""
    helper = np.where(np.abs(u[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = _cross(helper, u)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = _cross(u, x)
    return np.stack((x, y, u), axis=2)


class _CoalConvexSet(ObstacleSet):
    """Convex obstacles measured by coal, with facet planes to tell faces from edges.

    Subclasses set ``_shapes`` (M coal shapes), ``_tf`` (M coal transforms),
    ``_R`` (M, 3, 3), ``_t`` (M, 3), ``_bs_center`` (M, 3), ``_bs_radius`` (M,), and call
    :meth:`_pad_planes` with, per obstacle, its facet planes (normals (F, 3), offsets
    (F,)) in its local frame, ``normal . x <= offset`` inside.
    """

    count: int
    exact_margin: float
    dim = 3

    @abstractmethod
    def _setup(self) -> None:
        """Build the coal shapes."""

    def _init_common(self, exact_margin: float, field: str) -> None:
        # inf: every pair exact.
        self.exact_margin = real(exact_margin, f"{field}.exact_margin", "m", ge=0, finite=False)
        self._req = coal.DistanceRequest()
        self._req.gjk_tolerance = 1e-10
        self._res = coal.DistanceResult()
        self._caps: list = []
        self._cap_tf: list = []

    def _link_shapes(self, n: int) -> None:
        while len(self._caps) < n:
            self._caps.append(coal.Capsule(0.0, 0.0))
            self._cap_tf.append(coal.Transform3s())

    def _lower(self, seg_a, seg_b, radii) -> np.ndarray:
        mid = 0.5 * (seg_a + seg_b)
        half = 0.5 * np.linalg.norm(seg_b - seg_a, axis=1)
        dc = mid[:, None, :] - self._bs_center[None, :, :]
        dist = np.sqrt(np.einsum("lmd,lmd->lm", dc, dc))
        return dist - (half + radii)[:, None] - self._bs_radius[None, :]

    def _exact(self, seg_a, seg_b, radii, li, oi):
        """Coal distance of pairs (li, oi): rho, axis points, witnesses, unit normals."""
        n = li.size
        rho = np.empty(n)
        p_axis = np.empty((n, 3))
        witness = np.empty((n, 3))
        normal = np.empty((n, 3))
        links = np.unique(li)
        self._link_shapes(int(seg_a.shape[0]))
        ab = seg_b[links] - seg_a[links]
        length = np.linalg.norm(ab, axis=1)
        u = np.where(length[:, None] > 0, ab / np.maximum(length, _TINY)[:, None], [0.0, 0.0, 1.0])
        rot = _frames_along(u)
        mid = 0.5 * (seg_a[links] + seg_b[links])
        for k, link in enumerate(links):
            cap = self._caps[link]
            cap.radius = float(radii[link])
            cap.halfLength = 0.5 * float(length[k])
            tf = self._cap_tf[link]
            tf.setRotation(rot[k])
            tf.setTranslation(mid[k])
        req, res = self._req, self._res
        caps, cap_tf, shapes, tfs = self._caps, self._cap_tf, self._shapes, self._tf
        p1 = np.empty((n, 3))
        for k, (link, obs) in enumerate(zip(li.tolist(), oi.tolist(), strict=True)):
            res.clear()
            rho[k] = coal.distance(caps[link], cap_tf[link], shapes[obs], tfs[obs], req, res)
            normal[k] = res.normal  # from the link to the obstacle, for now
            p1[k] = res.getNearestPoint1()
            witness[k] = res.getNearestPoint2()
        p_axis[:] = p1 - radii[li][:, None] * normal
        normal *= -1.0
        return rho, p_axis, witness, normal

    def _is_face(self, oi: np.ndarray, witness: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Whether each witness lies on a facet whose outward normal is ``normal``."""
        r, t = self._R[oi], self._t[oi]
        w = np.einsum("kji,kj->ki", r, witness - t)  # witness in the obstacle's frame
        n = np.einsum("kji,kj->ki", r, normal)
        pn, po = self._pn[oi], self._po[oi]  # (k, F, 3), (k, F); padding never matches
        scale = 1e-7 * (1.0 + self._bs_radius[oi])
        on_plane = np.abs(np.einsum("kfd,kd->kf", pn, w) - po) < scale[:, None]
        aligned = np.einsum("kfd,kd->kf", pn, n) > 1.0 - 1e-8
        return np.any(on_plane & aligned, axis=1)

    def positions(self) -> np.ndarray:
        """See :meth:`ObstacleSet.positions`: each obstacle's frame origin."""
        return np.array(self._t)

    def set_positions(self, positions: np.ndarray) -> None:
        """See :meth:`ObstacleSet.set_positions`: coal shapes are kept, transforms moved."""
        delta = np.asarray(positions, dtype=float) - self._t
        if self._bs_center is not self._t:
            self._bs_center += delta
        self._t += delta
        for tf, t in zip(self._tf, self._t, strict=True):
            tf.setTranslation(t)

    def bounding_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """(M, 3) world centres [m] and (M,) radii [m] of the broad phase's spheres."""
        return np.array(self._bs_center), np.array(self._bs_radius)

    def _pad_planes(self, planes: list[tuple[np.ndarray, np.ndarray]]) -> None:
        f = max((p[0].shape[0] for p in planes), default=0)
        self._pn = np.zeros((len(planes), f, 3))
        self._po = np.full((len(planes), f), np.inf)
        for k, (nf, off) in enumerate(planes):
            self._pn[k, : nf.shape[0]] = nf
            self._po[k, : nf.shape[0]] = off

    def _query(self, seg_a, seg_b, radii, margin):
        rho = self._lower(seg_a, seg_b, radii)
        li, oi = np.nonzero(rho < margin)
        if li.size == 0:
            return rho, li, oi, None
        ex = self._exact(seg_a, seg_b, radii, li, oi)
        rho[li, oi] = ex[0]
        return rho, li, oi, ex

    def distances(self, seg_a, seg_b, radii):
        """See :meth:`ObstacleSet.distances`.

        Exact for pairs whose bounding spheres are nearer than ``exact_margin``; a lower
        bound (bounding spheres) for the others.
        """
        return self._query(seg_a, seg_b, radii, self.exact_margin)[0]

    def contacts(self, seg_a, seg_b, radii, reach, offset):
        """See :meth:`ObstacleSet.contacts`; ``rho`` as in :meth:`distances`."""
        rho, li, oi, ex = self._query(seg_a, seg_b, radii, max(reach, self.exact_margin))
        if ex is None:
            return rho, Contacts.empty(3)
        keep = ex[0] < reach
        if not keep.any():
            return rho, Contacts.empty(3)
        li, oi = li[keep], oi[keep]
        d, p_axis, witness, normal = (x[keep] for x in ex)
        s = d + radii[li]  # |point - other_point|
        face = self._is_face(oi, witness, normal)
        kappa = np.where(face, 0.0, 1.0 / np.maximum(s, _TINY))
        return rho, Contacts(
            link=li,
            point=p_axis,
            other_point=witness,
            normal=normal,
            rho=d,
            kappa=kappa,
            other_link=np.full(li.size, -1),
            obstacle=oi + offset,
        )


class Boxes(_CoalConvexSet):
    """Solid boxes (oriented cuboids).

    Args:
        centers: (M, 3) world centres [m].
        half_extents: (M, 3) half side lengths along the box axes [m], > 0.
        rotations: (M, 3, 3) or (3, 3) ``R_world_box``; identity when None.
        exact_margin: Pairs whose bounding spheres are nearer than this get coal's exact
            distance in :meth:`distances` [m] (within ``reach`` they always do); inf
            makes every pair exact.

    Raises:
        InputError: On non-finite values, a non-positive extent or a bad rotation.
    """

    def __init__(
        self,
        centers: np.ndarray,
        half_extents: np.ndarray,
        rotations: np.ndarray | None = None,
        exact_margin: float = 0.2,
    ) -> None:
        c = _points(centers, None, "obstacles.center")
        m = c.shape[0]
        h = array(half_extents, "obstacles.half_extents", "m", finite=False)
        h = (
            np.broadcast_to(h, (m, 3)).copy()
            if h.shape in ((), (1,), (3,), (1, 3))
            else _points(h, m, "obstacles.half_extents")
        )
        with np.errstate(over="ignore"):
            full = 2.0 * h  # the side lengths coal is given
        if not np.all(np.isfinite(full)) or np.any(h <= 0):
            raise InputError("obstacles.half_extents", "must be finite and > 0 [m]")
        self.centers = c
        self.half_extents = h
        self.rotations = _rotations(rotations, m, "obstacles.rotation")
        self.count = m
        self._init_common(exact_margin, "obstacles")
        self._setup()

    def _setup(self) -> None:
        self._R, self._t = self.rotations, self.centers
        self._shapes = [coal.Box(*(2.0 * h)) for h in self.half_extents]
        self._tf = [coal.Transform3s(r, t) for r, t in zip(self._R, self._t, strict=True)]
        self._bs_center = self.centers
        self._bs_radius = np.linalg.norm(self.half_extents, axis=1)
        eye = np.eye(3)
        self._pad_planes(
            [(np.concatenate((eye, -eye)), np.concatenate((h, h))) for h in self.half_extents]
        )

    def shapes(self) -> list[Shape]:
        """See :meth:`ObstacleSet.shapes`: one :class:`Box` each."""
        return [
            Box(c, h, r)
            for c, h, r in zip(self.centers, self.half_extents, self.rotations, strict=True)
        ]


class Meshes(_CoalConvexSet):
    """Mesh obstacles (STL, OBJ, ... through coal's loader), measured by their convex hulls.

    Distances are to the CONVEX HULL of each mesh: exact for convex meshes and a lower
    bound for others (never an over-estimate of the clearance). A signed distance of a
    triangle soup has no usable penetration depth, which the hull has.

    Args:
        files: M mesh file paths.
        positions: (M, 3) world position of each mesh's frame [m]; the origin when None.
        rotations: (M, 3, 3) or (3, 3) ``R_world_mesh``; identity when None.
        scale: Scale applied to the file's coordinates (e.g. 0.001 for millimetres);
            a number or (3,) per axis.
        exact_margin: As for :class:`Boxes` [m].
        field: Key named in errors about the files, e.g. ``"obstacles[2].file"``.

    Raises:
        InputError: On a missing or unreadable file (naming ``field``) or bad poses.
    """

    def __init__(
        self,
        files: Sequence[str | os.PathLike],
        positions: np.ndarray | None = None,
        rotations: np.ndarray | None = None,
        scale: float | np.ndarray = 1.0,
        exact_margin: float = 0.2,
        field: str = "obstacles.file",
    ) -> None:
        if isinstance(files, (str, os.PathLike)):
            files = [files]
        self.files = [os.fspath(f) for f in files]
        m = len(self.files)
        self.count = m
        self.field = field
        self.positions = (
            np.zeros((m, 3)) if positions is None else _points(positions, m, "obstacles.position")
        )
        self.rotations = _rotations(rotations, m, "obstacles.rotation")
        sc = array(scale, "obstacles.scale", finite=False)
        if sc.shape not in ((), (1,), (3,)):
            raise InputError("obstacles.scale",
                             f"must be one number or 3 numbers, got shape {sc.shape}")
        sc = np.broadcast_to(sc, (3,)).copy()
        if not np.all(np.isfinite(sc)) or np.any(sc <= 0):
            raise InputError("obstacles.scale", f"must be finite and > 0, got {scale}")
        self.scale = sc
        self._init_common(exact_margin, "obstacles")
        self._setup()

    def _setup(self) -> None:
        loader = coal.MeshLoader()
        shapes, centers, radii, planes = [], [], [], []
        self.hulls: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        """Per mesh, its hull in the mesh's frame: vertices (V, 3) [m], unit outward facet
        normals (F, 3) and offsets (F,) [m] (``n . x <= offset`` inside), triangles (T, 3)."""
        for path in self.files:
            if not os.path.isfile(path):
                raise InputError(self.field, f"mesh file not found: {path}")
            try:
                bvh = loader.load(path, self.scale)
                bvh.buildConvexHull(True, "Qt")
                hull = bvh.convex
            except (ValueError, RuntimeError) as exc:
                lines = [ln for ln in str(exc).splitlines() if ln.strip()]
                why = lines[-2] if len(lines) >= 2 else (lines[0] if lines else type(exc).__name__)
                raise InputError(self.field, f"cannot read mesh {path}: {why.strip()}") from exc
            if hull is None or hull.num_points < 4:
                raise InputError(self.field, f"mesh {path} has no 3-D convex hull")
            pts = np.asarray(hull.points(), dtype=float)
            c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
            shapes.append(hull)
            centers.append(c)
            radii.append(float(np.linalg.norm(pts - c, axis=1).max()))
            # coal keeps facet planes as n . x + offset = 0 with n outward.
            planes.append((np.asarray(hull.normals(), float), -np.asarray(hull.offsets(), float)))
            tris = np.array([[hull.polygons(i)[k] for k in range(3)]
                             for i in range(hull.num_polygons)], dtype=np.int64).reshape(-1, 3)
            self.hulls.append((pts, *planes[-1], tris))
        self._shapes = shapes
        self._R, self._t = self.rotations, self.positions
        self._tf = [coal.Transform3s(r, t) for r, t in zip(self._R, self._t, strict=True)]
        local = np.array(centers).reshape(-1, 3)
        self._bs_center = np.einsum("mij,mj->mi", self._R, local) + self._t
        self._bs_radius = np.array(radii)
        self._pad_planes(planes)

    def shapes(self) -> list[Shape]:
        """See :meth:`ObstacleSet.shapes`: one :class:`Mesh` each (the file, not its hull)."""
        return [
            Mesh(f, p, r, self.scale)
            for f, p, r in zip(self.files, self.positions, self.rotations, strict=True)
        ]


class Capsules(ObstacleSet):
    """Capsule obstacles (segments with a radius), exact in closed form.

    Args:
        starts: (M, 3) axis start points [m].
        ends: (M, 3) axis end points [m].
        radii: (M,) radii [m], >= 0 (0 is a bare segment).

    Raises:
        InputError: On non-finite values or a negative radius.
    """

    dim = 3

    def __init__(self, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> None:
        a = _points(starts, None, "obstacles.start")
        b = _points(ends, a.shape[0], "obstacles.end")
        r = array(radii, "obstacles.radius", "m", finite=False)
        if r.shape not in ((), (1,), (a.shape[0],)):
            raise InputError("obstacles.radius", f"must be {one_or_n(a.shape[0])} [m], "
                             f"got shape {r.shape}")
        r = np.broadcast_to(r, (a.shape[0],)).copy()
        bad = r[~(np.isfinite(r) & (r >= 0))]
        if bad.size:
            raise InputError("obstacles.radius", f"must be finite and >= 0 [m], got {bad[0]:g}")
        self.starts, self.ends, self.radii = a, b, r
        self.count = a.shape[0]

    def _axis(self, seg_a, seg_b, radii):
        n_l, m = seg_a.shape[0], self.count
        a1 = np.repeat(seg_a, m, axis=0)
        b1 = np.repeat(seg_b, m, axis=0)
        a2 = np.tile(self.starts, (n_l, 1))
        b2 = np.tile(self.ends, (n_l, 1))
        _, _, p1, p2 = closest_between_segments(a1, b1, a2, b2)
        diff = p1 - p2
        s = np.sqrt(np.einsum("pd,pd->p", diff, diff)).reshape(n_l, m)
        rho = s - radii[:, None] - self.radii[None, :]
        return p1.reshape(n_l, m, 3), p2.reshape(n_l, m, 3), s, rho

    def positions(self) -> np.ndarray:
        """See :meth:`ObstacleSet.positions`: the axis midpoints."""
        return 0.5 * (self.starts + self.ends)

    def set_positions(self, positions: np.ndarray) -> None:
        """See :meth:`ObstacleSet.set_positions`: both ends move together."""
        delta = np.asarray(positions, dtype=float) - 0.5 * (self.starts + self.ends)
        self.starts += delta
        self.ends += delta

    def shapes(self) -> list[Shape]:
        """See :meth:`ObstacleSet.shapes`: one :class:`Capsule` each."""
        return [
            Capsule(a, b, r) for a, b, r in zip(self.starts, self.ends, self.radii, strict=True)
        ]

    def distances(self, seg_a, seg_b, radii):
        """See :meth:`ObstacleSet.distances` (exact)."""
        return self._axis(seg_a, seg_b, radii)[3]

    def contacts(self, seg_a, seg_b, radii, reach, offset):
        """See :meth:`ObstacleSet.contacts`; the witness is on the obstacle's axis."""
        p1, p2, s, rho = self._axis(seg_a, seg_b, radii)
        li, oi = np.nonzero(rho < reach)
        if li.size == 0:
            return rho, Contacts.empty(3)
        si = np.maximum(s[li, oi], _TINY)
        return rho, Contacts(
            link=li,
            point=p1[li, oi],
            other_point=p2[li, oi],
            normal=(p1[li, oi] - p2[li, oi]) / si[:, None],
            rho=rho[li, oi],
            kappa=1.0 / si,
            other_link=np.full(li.size, -1),
            obstacle=oi + offset,
        )


class HalfSpaces(ObstacleSet):
    """Solid half-spaces ``{x : n . x <= d}``: a floor, a table top, a wall.

    The distance of a capsule is ``min(n . a, n . b) - d - r`` (signed: negative when the
    axis dips below the plane), its witness the projection of that end onto the plane,
    its normal n and its curvature 0.

    Args:
        normals: (M, 3) outward normals (need not be unit; normalised here).
        offsets: (M,) offsets d [m], in units of the normalised normal.
        points: Instead of ``offsets``, (M, 3) a point on each boundary plane [m].

    Raises:
        InputError: On a zero or non-finite normal, or not exactly one of offsets and
            points.
    """

    movable = False

    dim = 3

    def __init__(
        self,
        normals: np.ndarray,
        offsets: np.ndarray | None = None,
        points: np.ndarray | None = None,
    ) -> None:
        n = _points(normals, None, "obstacles.normal")
        big = np.max(np.abs(n), axis=1, keepdims=True)
        if np.any(big < 1e-12):
            raise InputError("obstacles.normal", "must be a non-zero vector")
        n = n / big  # scaled first: the norm of huge components must not overflow
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        m = n.shape[0]
        if (offsets is None) == (points is None):
            raise InputError("obstacles.offset", "give exactly one of offset and point")
        if points is not None:
            d = np.einsum("md,md->m", n, _points(points, m, "obstacles.point"))
        else:
            d = array(offsets, "obstacles.offset", "m", finite=False)
            if d.shape not in ((), (1,), (m,)):
                raise InputError("obstacles.offset", f"must be {one_or_n(m)} [m], "
                                 f"got shape {d.shape}")
            d = np.broadcast_to(d, (m,)).copy()
            if not np.all(np.isfinite(d)):
                raise InputError("obstacles.offset", "must be finite numbers [m]")
        self.normals, self.offsets = n, d
        self.count = m

    def _axis(self, seg_a, seg_b, radii):
        ha = seg_a @ self.normals.T - self.offsets[None, :]  # (L, M) heights of the ends
        hb = seg_b @ self.normals.T - self.offsets[None, :]
        use_b = hb < ha
        h = np.where(use_b, hb, ha)
        return h, use_b, h - radii[:, None]

    def distances(self, seg_a, seg_b, radii):
        """See :meth:`ObstacleSet.distances` (exact, signed)."""
        return self._axis(seg_a, seg_b, radii)[2]

    def contacts(self, seg_a, seg_b, radii, reach, offset):
        """See :meth:`ObstacleSet.contacts`; ``normal`` is the plane's, ``kappa`` is 0."""
        h, use_b, rho = self._axis(seg_a, seg_b, radii)
        li, oi = np.nonzero(rho < reach)
        if li.size == 0:
            return rho, Contacts.empty(3)
        p = np.where(use_b[li, oi][:, None], seg_b[li], seg_a[li])
        n = self.normals[oi]
        return rho, Contacts(
            link=li,
            point=p,
            other_point=p - h[li, oi][:, None] * n,
            normal=n,
            rho=rho[li, oi],
            kappa=np.zeros(li.size),
            other_link=np.full(li.size, -1),
            obstacle=oi + offset,
        )

    def shapes(self) -> list[Shape]:
        """See :meth:`ObstacleSet.shapes`: one :class:`HalfSpace` each."""
        return [HalfSpace(n, d) for n, d in zip(self.normals, self.offsets, strict=True)]
