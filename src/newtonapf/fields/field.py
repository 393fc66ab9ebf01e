"""Base of every potential field, and its contribution to the optimiser."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState


@dataclass(frozen=True)
class Terms:
    """One field's contribution at one configuration, over its m active control points.

    Each control point has a k-dimensional task coordinate x (a Cartesian position, a
    relative position, a rotation error, or a joint coordinate) with Jacobian
    ``J = dx/dq``.

    Attributes:
        value: The field's potential [J].
        jac: (m, k, nq) task Jacobians.
        grad: (m, k) gradient of the potential in task coordinates.
        hess: (m, k, k) Hessian of the potential in task coordinates (symmetric).
        curvature: (nq, nq) arm-curvature term ``sum grad . d2x/dq2``, present only when
            the full Hessian was asked for; eq. 3 of the paper leaves it out.
    """

    value: float
    jac: np.ndarray
    grad: np.ndarray
    hess: np.ndarray
    curvature: np.ndarray | None = None


class Field(ABC):
    """A potential term. Subclasses write only what is specific to them.

    Attributes:
        reach: Obstacle distance within which this field needs closest points [m].
        self_reach: Self-collision distance within which it needs closest points [m].
    """

    reach: float = 0.0
    self_reach: float = 0.0

    @abstractmethod
    def value(self, state: RobotState, prox: Proximity) -> float:
        """The potential at ``state`` [J]; +inf inside a forbidden zone."""

    @abstractmethod
    def terms(self, state: RobotState, prox: Proximity, full: bool = False) -> Terms | None:
        """The contribution at ``state``, or None when no control point is active.

        Args:
            state: The robot at one configuration.
            prox: Distances at that configuration.
            full: Also compute the arm-curvature term (the exact Hessian with the
                closest points held fixed).
        """


def distance_terms(
    state: RobotState,
    contacts: Contacts,
    u: np.ndarray,
    du: np.ndarray,
    d2u: np.ndarray,
    full: bool,
) -> Terms:
    """Turn a profile u(rho) at contact pairs into task-space terms.

    With ``n`` the unit normal and ``kappa`` the distance's curvature,
    ``grad_p u = u' n`` and ``hess_p u = u'' n n^T + u' kappa (I - n n^T)``. The task
    coordinate is the control point, or for self pairs the difference of the two links'
    points, whose Jacobian is ``J_a - J_b``.

    Args:
        state: The robot at one configuration.
        contacts: The m active pairs.
        u: (m,) profile values [J].
        du: (m,) first derivatives [J/m].
        d2u: (m,) second derivatives [J/m^2].
        full: Also compute the arm-curvature term.
    """
    n = contacts.normal
    dim = n.shape[1]
    grad = du[:, None] * n
    # u'' n n^T + u' kappa (I - n n^T) = u' kappa I + (u'' - u' kappa) n n^T
    tang = du * contacts.kappa
    hess = ((d2u - tang)[:, None, None] * n[:, :, None]) * n[:, None, :]
    hess += tang[:, None, None] * np.eye(dim)
    jac = state.point_jacobians(contacts.link, contacts.point)
    is_pair = contacts.other_link >= 0
    if is_pair.any():
        jac[is_pair] -= state.point_jacobians(
            contacts.other_link[is_pair], contacts.other_point[is_pair]
        )
    curvature = None
    if full:
        links = np.concatenate((contacts.link, contacts.other_link[is_pair]))
        points = np.concatenate((contacts.point, contacts.other_point[is_pair]))
        forces = np.concatenate((grad, -grad[is_pair]))
        curvature = state.point_curvature(links, points, forces)
    return Terms(float(u.sum()), jac, grad, hess, curvature)
