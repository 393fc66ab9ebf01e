"""Named result types for distance queries."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Contacts:
    """Closest-point pairs between links and obstacles, or between two links.

    The distance is measured between surfaces: ``rho = |point - other_point| - radii``
    for round shapes. Its Cartesian Hessian with ``other_point`` held fixed is
    ``kappa (I - n n^T)``: ``kappa = 1 / |point - other_point|`` for round shapes and 0
    for flat faces.

    Attributes:
        link: (m,) link whose axis carries ``point``.
        point: (m, d) control point on that link's axis [m].
        other_point: (m, d) closest point of the obstacle's core (centre, axis or
            surface) or of the other link's axis [m].
        normal: (m, d) unit vector from ``other_point`` to ``point``.
        rho: (m,) surface distance [m].
        kappa: (m,) curvature of the distance across the normal [1/m].
        other_link: (m,) the second link for self-collision pairs, -1 for obstacles.
        obstacle: (m,) obstacle index, -1 for self-collision pairs.
    """

    link: np.ndarray
    point: np.ndarray
    other_point: np.ndarray
    normal: np.ndarray
    rho: np.ndarray
    kappa: np.ndarray
    other_link: np.ndarray
    obstacle: np.ndarray

    def __len__(self) -> int:
        return int(self.link.shape[0])

    def take(self, index: np.ndarray) -> Contacts:
        """The subset at ``index`` (an index array or boolean mask)."""
        return Contacts(*(getattr(self, f)[index] for f in Contacts.__dataclass_fields__))

    @staticmethod
    def empty(dim: int) -> Contacts:
        """No contacts, in ``dim`` dimensions."""
        i = np.zeros(0, dtype=int)
        v = np.zeros((0, dim))
        f = np.zeros(0)
        return Contacts(i, v, v, v, f, f, i, i)

    @staticmethod
    def concatenate(parts: list[Contacts], dim: int) -> Contacts:
        """Join several contact sets into one."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return Contacts.empty(dim)
        if len(parts) == 1:
            return parts[0]
        return Contacts(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in Contacts.__dataclass_fields__)
        )
