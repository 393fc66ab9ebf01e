"""Obstacles. Each kind computes its surface distance to every link capsule."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.segments import project_points_on_segments
from newtonapf.geometry.shapes import Shape, Sphere
from newtonapf.validation import array, one_or_n


class ObstacleSet(ABC):
    """A group of obstacles of one kind.

    Attributes:
        count: Number of obstacles M in the group.
        dim: Workspace dimension, 2 or 3 (checked against the robot's by every
            :class:`~newtonapf.problem.Problem`); None when a kind does not say.
    """

    count: int
    dim: int | None = None

    @abstractmethod
    def distances(self, seg_a: np.ndarray, seg_b: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """(L, M) surface distance of every link capsule to every obstacle [m].

        Args:
            seg_a: (L, d) capsule axis starts [m].
            seg_b: (L, d) capsule axis ends [m].
            radii: (L,) capsule radii [m].
        """

    @abstractmethod
    def contacts(
        self,
        seg_a: np.ndarray,
        seg_b: np.ndarray,
        radii: np.ndarray,
        reach: float,
        offset: int,
    ) -> tuple[np.ndarray, Contacts]:
        """Distances of all pairs, and the closest points of pairs nearer than ``reach``.

        Args:
            seg_a: (L, d) capsule axis starts [m].
            seg_b: (L, d) capsule axis ends [m].
            radii: (L,) capsule radii [m].
            reach: Pairs with ``rho < reach`` [m] get closest points.
            offset: Index of this group's first obstacle in the world.

        Returns:
            rho: (L, M) surface distances [m].
            contacts: The pairs within reach.
        """


    movable: bool = True
    """Whether :meth:`set_positions` may translate the group."""

    def positions(self) -> np.ndarray:
        """(M, d) each obstacle's reference point [m].

        The centre of a sphere, circle or box, the midpoint of a capsule's axis, a mesh's
        ``position``: the point that a scene's ``velocity`` or ``path`` moves.
        """
        raise NotImplementedError(f"{type(self).__name__} has no reference points")

    def set_positions(self, positions: np.ndarray) -> None:
        """Translate every obstacle of the group rigidly, in place, to new reference points.

        Args:
            positions: (M, d) new reference points [m], in the order of the group.
        """
        raise NotImplementedError(f"{type(self).__name__} cannot move")

    def shapes(self) -> list[Shape]:
        """The group's M obstacles as drawable shapes, in the group's order, as they stand now.

        See :mod:`newtonapf.geometry.shapes`.
        """
        raise NotImplementedError(f"{type(self).__name__} cannot describe its shapes")


class Spheres(ObstacleSet):
    """Spheres (circles in 2-D), including points of radius 0.

    Args:
        centers: (M, d) centres [m], d = 2 or 3.
        radii: (M,) radii [m], >= 0 (or one for all).

    Attributes:
        dim: Workspace dimension d.

    Raises:
        InputError: On non-finite values or a negative radius.
    """

    def __init__(self, centers: np.ndarray, radii: np.ndarray) -> None:
        centers = np.atleast_2d(array(centers, "obstacles.center", "m"))
        if centers.ndim != 2 or centers.shape[1] not in (2, 3):
            raise InputError(
                "obstacles.center", f"must have shape (M, 2) or (M, 3), got {centers.shape}"
            )
        radii = array(radii, "obstacles.radius", "m")
        if radii.shape not in ((), (1,), (centers.shape[0],)):
            raise InputError("obstacles.radius", f"must be {one_or_n(centers.shape[0])} [m], "
                             f"got shape {radii.shape}")
        radii = np.broadcast_to(radii, (centers.shape[0],)).copy()
        if np.any(radii < 0):
            raise InputError("obstacles.radius",
                             f"must be finite and >= 0 [m], got {radii[radii < 0][0]:g}")
        self.centers = centers
        self.radii = radii
        self.count = centers.shape[0]
        self.dim = int(centers.shape[1])

    def _axis(self, seg_a, seg_b, radii):
        # Squared axis distances from scalar products only, (L, M), with no (L, M, d)
        # temporaries: |c - a - t ab|^2 = |c - a|^2 - 2 t (c - a).ab + t^2 |ab|^2.
        t, ab, den, ac_ab = project_points_on_segments(seg_a, seg_b, self.centers)
        cc = np.einsum("md,md->m", self.centers, self.centers)
        aa = np.einsum("ld,ld->l", seg_a, seg_a)
        s2 = (cc[None, :] + aa[:, None]) - 2.0 * (seg_a @ self.centers.T)
        s2 -= t * (2.0 * ac_ab.T - t * den)
        s = np.sqrt(np.maximum(s2, 0.0))
        rho = s - (radii[:, None] + self.radii[None, :])
        return t, ab, rho

    def distances(self, seg_a, seg_b, radii):
        """See :meth:`ObstacleSet.distances`."""
        return self._axis(seg_a, seg_b, radii)[2]

    def contacts(self, seg_a, seg_b, radii, reach, offset):
        """See :meth:`ObstacleSet.contacts`."""
        t, ab, rho = self._axis(seg_a, seg_b, radii)
        li, oi = np.nonzero(rho < reach)
        if li.size == 0:
            return rho, Contacts.empty(seg_a.shape[1])
        # Exact closest points and distances for the active pairs only.
        p = seg_a[li] + t[li, oi][:, None] * ab[li]
        c = self.centers[oi]
        diff = p - c
        s = np.sqrt(np.einsum("md,md->m", diff, diff))
        r = s - radii[li] - self.radii[oi]
        rho[li, oi] = r
        # s > 0 wherever rho > rho0 >= 0 or radii > 0; guard the exact-touch case only.
        safe = np.maximum(s, 1e-300)
        return rho, Contacts(
            link=li,
            point=p,
            other_point=c,
            normal=diff / safe[:, None],
            rho=r,
            kappa=1.0 / safe,
            other_link=np.full(li.size, -1),
            obstacle=oi + offset,
        )

    def positions(self) -> np.ndarray:
        """See :meth:`ObstacleSet.positions`: the centres."""
        return self.centers.copy()

    def set_positions(self, positions: np.ndarray) -> None:
        """See :meth:`ObstacleSet.set_positions`."""
        self.centers[...] = positions

    def shapes(self) -> list[Shape]:
        """See :meth:`ObstacleSet.shapes`: one :class:`Sphere` each (a disc in 2-D)."""
        return [Sphere(c, r) for c, r in zip(self.centers, self.radii, strict=True)]
