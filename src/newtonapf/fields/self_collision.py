"""Repulsion between non-adjacent links of the robot itself."""

from __future__ import annotations

from newtonapf.errors import InputError
from newtonapf.fields.barrier import Barrier
from newtonapf.fields.field import Field, Terms, distance_terms
from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState


class SelfCollisionRepulsion(Field):
    """``sum_(a,b) u(rho_ab)`` over the robot's self-collision pairs.

    Both links move: the task coordinate is ``p_a - p_b`` with Jacobian ``J_a - J_b``.

    Args:
        barrier: The profile, with rho0 and rho1 in metres.
    """

    def __init__(self, barrier: Barrier) -> None:
        if not isinstance(barrier, Barrier):
            raise InputError("field", f"needs a Barrier, got {type(barrier).__name__}")
        self.barrier = barrier
        self.self_reach = barrier.rho1

    def value(self, state: RobotState, prox: Proximity) -> float:
        """See :meth:`Field.value`."""
        rho = prox.self_contacts.rho
        near = rho[rho < self.barrier.rho1]
        return float(self.barrier.near_value(near).sum()) if near.size else 0.0

    def terms(self, state: RobotState, prox: Proximity, full: bool = False) -> Terms | None:
        """See :meth:`Field.terms`."""
        c = prox.self_contacts
        if len(c) == 0:
            return None
        u, du, d2u = self.barrier.derivatives(c.rho)
        return distance_terms(state, c, u, du, d2u, full)
