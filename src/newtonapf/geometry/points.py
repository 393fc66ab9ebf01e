"""A point cloud (a depth camera's or a lidar's) as ONE obstacle: the reference path.

The cloud is N centres with one radius r. Its surface distance to a link capsule is
``min_k |p_i(c_k) - c_k| - r_link - r`` over its points c_k (p_i(c) the point of the
link's axis closest to c): the distance to the nearest sphere of the cloud, with that
sphere's closest points, normal and curvature (``1 / |p - c|``), so the repulsion's
gradient and Hessian are exactly those of a sphere obstacle at the nearest point. An
empty cloud is no obstacle: its distance is +inf.

The points have no velocity (a sensor refreshes them: :meth:`World.update_points
<newtonapf.geometry.proximity.World.update_points>`), and the group cannot be moved by
``World.update``. This is the brute-force reference; the compiled kernels measure the
same distance through a uniform-grid broad phase (:mod:`newtonapf.kernels.cloud`).
"""

from __future__ import annotations

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.obstacles import ObstacleSet
from newtonapf.geometry.shapes import PointCloud, Shape


def check_points(points: object, field: str, dim: int = 3) -> np.ndarray:
    """(N, dim) finite point centres [m] (N = 0 allowed), or an :class:`InputError`.

    Args:
        points: An (N, dim) array-like; an empty list is an empty cloud.
        field: The key or argument named in the message.
        dim: The workspace dimension.
    """
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"must be an (N, {dim}) array of numbers [m], got "
                         f"{type(points).__name__}") from None
    if p.size == 0:
        return np.zeros((0, dim))
    if p.ndim != 2 or p.shape[1] != dim:
        raise InputError(field, f"must be an (N, {dim}) array of numbers [m], got shape "
                         f"{p.shape}")
    if not np.all(np.isfinite(p)):
        bad = int(np.argwhere(~np.isfinite(p))[0, 0])
        raise InputError(field, f"must be finite numbers [m], got {p[bad].tolist()} in row "
                         f"{bad}")
    return np.ascontiguousarray(p)


def check_radius(radius: object, field: str) -> float:
    """A point radius: a finite number > 0 [m], or an :class:`InputError`."""
    try:
        r = float(radius)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(field, f"must be a number > 0 [m], got {radius!r}") from None
    if not (np.isfinite(r) and r > 0.0):
        raise InputError(field, f"must be finite and > 0 [m], got {radius!r}")
    return r


class Points(ObstacleSet):
    """One point-cloud obstacle: N centres of one radius (see the module docstring).

    Args:
        points: (N, d) centres [m], d = 2 or 3; N = 0 is an empty cloud (no obstacle).
        radius: Radius of every point [m], > 0 (the sensor's resolution or noise).
        dim: d, needed only for an empty cloud (default 3).

    Attributes:
        points: (N, d) the centres [m].
        radius: The point radius [m].
        count: 1 (the cloud is one obstacle).
        dim: d.

    Raises:
        InputError: On non-finite points, a wrong shape or a radius not > 0.
    """

    movable = False
    count = 1

    def __init__(self, points: np.ndarray, radius: float, dim: int | None = None) -> None:
        p = np.asarray(points) if not isinstance(points, list) else points
        d = dim if dim is not None else (int(np.shape(p)[1]) if np.ndim(p) == 2 and np.size(p)
                                         else 3)
        if d not in (2, 3):
            raise InputError("obstacles.points", f"must be (N, 2) or (N, 3) [m], got {d}-D")
        self.dim = d
        self.points = check_points(points, "obstacles.points", d)
        self.radius = check_radius(radius, "obstacles.radius")

    def set_points(self, points: np.ndarray, field: str = "World.update_points") -> None:
        """Replace the cloud (N may change; an empty one is no obstacle).

        Raises:
            InputError: On non-finite points or a wrong shape.
        """
        self.points = check_points(points, field, self.dim)

    def _nearest(self, seg_a, seg_b):
        """Per link: the nearest point's index, the axis point and the axis distance."""
        n_l = seg_a.shape[0]
        ab = seg_b - seg_a
        den = np.maximum(np.einsum("ld,ld->l", ab, ab), 1e-300)
        # (L, N) projection parameters, then the (L, N) squared axis distances.
        t = np.clip(((self.points[None, :, :] - seg_a[:, None, :]) @ ab[:, :, None])[..., 0]
                    / den[:, None], 0.0, 1.0)
        diff = seg_a[:, None, :] + t[..., None] * ab[:, None, :] - self.points[None, :, :]
        s2 = np.einsum("lnd,lnd->ln", diff, diff)
        k = np.argmin(s2, axis=1)
        rows = np.arange(n_l)
        p = seg_a + t[rows, k][:, None] * ab
        return k, p, np.sqrt(s2[rows, k])

    def distances(self, seg_a, seg_b, radii):
        """See :meth:`ObstacleSet.distances`: (L, 1), +inf for an empty cloud."""
        if self.points.shape[0] == 0:
            return np.full((seg_a.shape[0], 1), np.inf)
        _, _, s = self._nearest(seg_a, seg_b)
        return (s - radii - self.radius)[:, None]

    def lower(self, seg_a, seg_b, radii) -> np.ndarray:
        """(L,) the bounding-sphere lower bound of each link's distance [m].

        The sphere is centred on the cloud's bounding box, as the compiled kernels'
        (:func:`newtonapf.kernels.obstacles.lower_bound`).
        """
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        centre = 0.5 * (hi + lo)
        d = self.points - centre
        bound = float(np.sqrt(np.max(np.einsum("nd,nd->n", d, d)))) + self.radius
        half = 0.5 * np.linalg.norm(seg_b - seg_a, axis=1)
        return np.linalg.norm(0.5 * (seg_a + seg_b) - centre, axis=1) - (half + radii) - bound

    def contacts(self, seg_a, seg_b, radii, reach, offset):
        """See :meth:`ObstacleSet.contacts`: the nearest point's sphere, per link.

        As the compiled kernels do, a link whose distance is at or beyond ``reach`` gets
        a lower bound, itself at or beyond it: the bounding-sphere bound when that is,
        else ``reach``.
        """
        dim = seg_a.shape[1]
        if self.points.shape[0] == 0:
            return np.full((seg_a.shape[0], 1), np.inf), Contacts.empty(dim)
        k, p, s = self._nearest(seg_a, seg_b)
        exact = s - radii - self.radius
        lower = self.lower(seg_a, seg_b, radii)
        rho = np.where(lower >= reach, lower,
                       np.where(exact <= reach, exact, np.maximum(lower, reach)))
        li = np.nonzero(rho < reach)[0]
        if li.size == 0:
            return rho[:, None], Contacts.empty(dim)
        c = self.points[k[li]]
        diff = p[li] - c
        safe = np.maximum(s[li], 1e-300)
        rho[li] = exact[li]
        return rho[:, None], Contacts(
            link=li,
            point=p[li],
            other_point=c,
            normal=diff / safe[:, None],
            rho=rho[li],
            kappa=1.0 / safe,
            other_link=np.full(li.size, -1),
            obstacle=np.full(li.size, offset),
        )

    def positions(self) -> np.ndarray:
        """See :meth:`ObstacleSet.positions`: a cloud has none (one NaN row)."""
        return np.full((1, self.dim), np.nan)

    def shapes(self) -> list[Shape]:
        """See :meth:`ObstacleSet.shapes`: one :class:`PointCloud`."""
        return [PointCloud(self.points, self.radius)]
