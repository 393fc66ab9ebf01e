"""Repulsion from joint limits, in joint space."""

from __future__ import annotations

import numpy as np

from newtonapf.errors import InputError
from newtonapf.fields.barrier import Barrier
from newtonapf.fields.field import Field, Terms
from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState
from newtonapf.validation import array, check_limit_order


class JointLimitRepulsion(Field):
    """``sum_i u(q_i - lower_i) + u(upper_i - q_i)`` with u a :class:`Barrier` in radians.

    The task coordinate of each active limit is the joint itself, so its Jacobian is a
    row of the identity (with sign).

    Args:
        barrier: The profile, rho0 and rho1 in radians from the limit.
        lower: (nq,) lower limits [rad], -inf for none.
        upper: (nq,) upper limits [rad], +inf for none.
    """

    def __init__(self, barrier: Barrier, lower: np.ndarray, upper: np.ndarray) -> None:
        if not isinstance(barrier, Barrier):
            raise InputError("field.joint_limits", f"needs a Barrier, got {type(barrier).__name__}")
        lo = array(lower, "robot.lower", "rad", shape=(None,), finite=False)
        hi = array(upper, "robot.upper", "rad", shape=(lo.size,), finite=False)
        check_limit_order(lo, hi, "robot.lower")
        self.barrier = barrier
        self.lower = lo
        self.upper = hi

    def margins(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((nq,), (nq,)) distance of q above its lower and below its upper limit [rad]."""
        return q - self.lower, self.upper - q

    def value(self, state: RobotState, prox: Proximity) -> float:
        """See :meth:`Field.value`."""
        lo, hi = self.margins(state.q)
        m = np.concatenate((lo, hi))
        near = m[m < self.barrier.rho1]
        return float(self.barrier.value(near).sum()) if near.size else 0.0

    def terms(self, state: RobotState, prox: Proximity, full: bool = False) -> Terms | None:
        """See :meth:`Field.terms`; the curvature term is zero (the map is linear)."""
        lo, hi = self.margins(state.q)
        nq = lo.shape[0]
        m = np.concatenate((lo, hi))
        act = np.nonzero(m < self.barrier.rho1)[0]
        if act.size == 0:
            return None
        u, du, d2u = self.barrier.derivatives(m[act])
        joint = act % nq
        sign = np.where(act < nq, 1.0, -1.0)
        jac = np.zeros((act.size, 1, nq))
        jac[np.arange(act.size), 0, joint] = sign
        return Terms(
            float(u.sum()), jac, du[:, None], d2u[:, None, None],
            np.zeros((nq, nq)) if full else None,
        )
