"""Eq. 6: repulsion of each link from each obstacle, at the link's closest point."""

from __future__ import annotations

from newtonapf.errors import InputError
from newtonapf.fields.barrier import Barrier
from newtonapf.fields.field import Field, Terms, distance_terms
from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState


class ObstacleRepulsion(Field):
    """``sum_(i,j) u(rho_ij)`` over link/obstacle pairs, with u a :class:`Barrier`.

    Args:
        barrier: The profile, with rho0 and rho1 in metres.
    """

    def __init__(self, barrier: Barrier) -> None:
        if not isinstance(barrier, Barrier):
            raise InputError("field", f"needs a Barrier, got {type(barrier).__name__}")
        self.barrier = barrier
        self.reach = barrier.rho1

    def value(self, state: RobotState, prox: Proximity) -> float:
        """See :meth:`Field.value`."""
        # The proximity query returned every pair within reach >= rho1.
        rho = prox.obstacle.rho
        near = rho[rho < self.barrier.rho1]
        return float(self.barrier.near_value(near).sum()) if near.size else 0.0

    def terms(self, state: RobotState, prox: Proximity, full: bool = False) -> Terms | None:
        """See :meth:`Field.terms`."""
        c = prox.obstacle
        keep = c.rho < self.barrier.rho1
        if not keep.any():
            return None
        if not keep.all():
            c = c.take(keep)
        u, du, d2u = self.barrier.derivatives(c.rho)
        return distance_terms(state, c, u, du, d2u, full)


def influence_distance(problem) -> float:
    """rho1 of a problem's obstacle repulsion [m]: beyond it no obstacle pushes; 0 without one.

    Args:
        problem: A :class:`~newtonapf.problem.Problem`.
    """
    return max((f.barrier.rho1 for f in problem.fields if isinstance(f, ObstacleRepulsion)),
               default=0.0)
