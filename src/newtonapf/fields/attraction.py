"""Eq. 5: the quadratic attraction of the end effector to the goal position."""

from __future__ import annotations

import numpy as np

from newtonapf.errors import InputError
from newtonapf.fields.field import Field, Terms
from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState
from newtonapf.validation import array, real


class PositionAttraction(Field):
    """``u = 0.5 k_att |x_ef - x_goal|^2``.

    Args:
        goal: (d,) goal position [m].
        k_att: Attraction gain [J/m^2], > 0.
    """

    def __init__(self, goal: np.ndarray, k_att: float = 1.0) -> None:
        goal = array(goal, "goal.position", "m", shape=(None,))
        if goal.size not in (2, 3):
            raise InputError("goal.position", f"must be 2 or 3 numbers [m], got {goal.size}")
        self.goal = goal
        self.k_att = real(k_att, "field.k_att", "J/m^2", gt=0)

    def error(self, state: RobotState) -> np.ndarray:
        """(d,) ``x_ef - x_goal`` [m]."""
        return state.p_world_ee - self.goal

    def value(self, state: RobotState, prox: Proximity) -> float:
        """See :meth:`Field.value`."""
        e = self.error(state)
        return 0.5 * self.k_att * float(e @ e)

    def terms(self, state: RobotState, prox: Proximity, full: bool = False) -> Terms:
        """See :meth:`Field.terms`; the Cartesian Hessian is ``k_att I``."""
        e = self.error(state)
        dim = e.shape[0]
        grad = self.k_att * e
        jac = state.ee_jacobian()[None]
        curvature = state.ee_curvature(grad) if full else None
        return Terms(
            0.5 * self.k_att * float(e @ e), jac, grad[None], self.k_att * np.eye(dim)[None],
            curvature,
        )
