"""The recovery direction: how to leave a forbidden zone fastest.

A control tick can start inside a forbidden zone when an obstacle moves into the arm
faster than the arm can retreat. No potential is defined there, so the tick instead
follows the gradient of the violated clearances: for a link/obstacle pair with unit
normal n from the obstacle to the link's closest point p, ``d rho / dq = J_p^T n``; for
a self pair, ``(J_a - J_b)^T n``; for a joint beyond its limit (or the joint-limit
barrier's pole), the unit vector back inside. Each violated term is weighted by its
depth plus a small floor, so the deepest violation dominates and none is ignored.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from newtonapf.geometry.contacts import Contacts
from newtonapf.problem import Evaluation, Problem

_FLOOR = 1e-3
"""Weight added to every violated term [m or rad], so that a pair just at its zone counts."""


def recovery_direction(problem: Problem, ev: Evaluation, margin: float = 0.0) -> np.ndarray:
    """(nq,) joint direction that increases the violated clearances fastest [rad per unit].

    Args:
        problem: The problem.
        ev: An evaluation whose clearance is not safe, or is within ``margin`` of it.
        margin: Clearance [m] (or [rad] for joints) below which a pair counts as
            violated: 0 for a recovery, more to evade a pair that is about to be.

    Returns:
        The depth-weighted sum of the violated clearances' joint gradients; zeros when
        nothing is violated (or no gradient exists, e.g. a point exactly on a centre).
    """
    state = ev.state
    d = _pairs_gradient(state, ev.prox.obstacle, problem.rho0 + margin, problem.nq)
    d += _pairs_gradient(state, ev.prox.self_contacts, problem.self_rho0 + margin, problem.nq)
    robot = problem.robot
    if robot.has_limits:
        pole = problem.joint_rho0 or 0.0
        q = state.q
        low = (robot.lower + pole + margin) - q
        high = q - (robot.upper - pole - margin)
        d += np.where(low >= 0.0, low + _FLOOR, 0.0)
        d -= np.where(high >= 0.0, high + _FLOOR, 0.0)
    return d


def _pairs_gradient(state: Any, c: Contacts, threshold: float, nq: int) -> np.ndarray:
    """(nq,) depth-weighted sum of ``J^T n`` over the pairs with ``rho <= threshold``.

    For a self pair the task Jacobian is ``J_a - J_b`` (both links move).
    """
    d = np.zeros(nq)
    if not len(c):
        return d
    depth = threshold - c.rho
    bad = np.nonzero(depth >= 0.0)[0]
    if bad.size:
        jac = state.point_jacobians(c.link[bad], c.point[bad])
        other = c.other_link[bad] >= 0
        if other.any():
            jac[other] -= state.point_jacobians(c.other_link[bad][other],
                                                c.other_point[bad][other])
        w = (depth[bad] + _FLOOR)[:, None] * c.normal[bad]
        d += np.einsum("mkn,mk->n", jac, w)
    return d
