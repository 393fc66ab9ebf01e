"""Attraction of the goal frame's orientation to a goal orientation.

``u = 0.5 k_ori |e|^2`` with ``e = log3(R_world_ee R_goal^T)``, the world-frame rotation
vector that takes the goal orientation to the current one (``|e|`` is the angle between
them, in [0, pi]). See docs/orientation.md for the derivation of the terms.
"""

from __future__ import annotations

import numpy as np

from newtonapf.errors import InputError
from newtonapf.fields.field import Field, Terms
from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState
from newtonapf.validation import array, real


def quaternion_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a quaternion given as (w, x, y, z); normalised first.

    Raises:
        InputError: ``goal.orientation`` on a zero-norm or non-finite quaternion.
    """
    try:
        q = array(wxyz, "goal.orientation", shape=(4,))
    except InputError:
        raise InputError("goal.orientation", "must be 4 finite numbers (w, x, y, z)") from None
    big = float(np.max(np.abs(q)))
    n = big * float(np.linalg.norm(q / big)) if big > 0 else 0.0  # no overflow
    if n < 1e-12:
        raise InputError("goal.orientation", "quaternion (w, x, y, z) has zero norm")
    w, x, y, z = (q / big) / (n / big)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def log3(r: np.ndarray) -> np.ndarray:
    """(3,) rotation vector of a rotation matrix, angle in [0, pi].

    The angle is ``atan2(sin, cos)`` (accurate everywhere); the axis comes from the skew
    part of r below pi/2 and from its symmetric part ``(1 - cos) a a^T`` above, where the
    skew part vanishes.
    """
    c = 0.5 * (np.trace(r) - 1.0)
    v = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])  # sin * a
    s = float(np.linalg.norm(v))
    theta = float(np.arctan2(s, c))
    if theta < 1e-6:
        return v * (1.0 + theta * theta / 6.0)
    if c > 0.0:
        return v * (theta / s)
    b = 0.5 * (r + r.T) - c * np.eye(3)
    k = int(np.argmax(np.diag(b)))
    a = b[:, k] / np.linalg.norm(b[:, k])
    return theta * (a if a @ v >= 0.0 else -a)


def _sym_left_jacobian_inverse(e: np.ndarray) -> np.ndarray:
    """Symmetric part of ``J_l^{-1}(e)``: ``I + beta [e]x^2``, eigenvalues 1 and (t/2)cot(t/2)."""
    t2 = float(e @ e)
    t = np.sqrt(t2)
    if t < 1e-4:
        beta = 1.0 / 12.0 + t2 / 720.0
    else:
        beta = 1.0 / t2 - 0.5 / (t * np.tan(0.5 * t))  # (1 + cos t) / sin t = cot(t / 2)
    s = _skew(e)
    return np.eye(3) + beta * (s @ s)


class OrientationAttraction(Field):
    """``u = 0.5 k_ori |log3(R_world_ee R_goal^T)|^2``.

    Its task coordinate is the goal frame's world rotation, with the angular Jacobian
    ``J_w`` (3, nq) as task Jacobian; the task gradient is ``k_ori e`` (exact), the task
    Hessian ``k_ori I_3`` (Gauss-Newton, positive definite). With ``full=True`` the task
    Hessian is the symmetric part of ``k_ori J_l^{-1}(e)`` and the curvature term holds
    the rest, so that ``J_w^T H J_w + curvature`` is the exact joint-space Hessian.

    Needs a state with ``R_world_ee`` and ``ee_angular_jacobian()`` (a
    :class:`~newtonapf.kinematics.pinocchio_robot.PinocchioState`).

    Args:
        goal: Goal orientation: a quaternion (4,) in (w, x, y, z) order (normalised
            here), or a (3, 3) rotation matrix ``R_world_goal``.
        k_ori: Gain [J/rad^2], > 0.

    Raises:
        InputError: ``goal.orientation`` on a zero-norm quaternion or a matrix that is
            not a rotation; ``field.k_ori`` on a bad gain.
    """

    def __init__(self, goal: np.ndarray, k_ori: float = 1.0) -> None:
        g = array(goal, "goal.orientation", finite=False)
        if g.shape == (4,):
            r = quaternion_to_matrix(g)
        elif g.shape == (3, 3):
            if (
                not np.all(np.isfinite(g))
                or not np.allclose(g.T @ g, np.eye(3), atol=1e-6)
                or (np.linalg.det(g) < 0)
            ):
                raise InputError("goal.orientation", "must be a rotation matrix")
            r = g
        else:
            raise InputError(
                "goal.orientation",
                f"must be a quaternion (w, x, y, z) or a 3x3 matrix, got shape {g.shape}",
            )
        self.R_world_goal = r
        self.k_ori = real(k_ori, "field.k_ori", "J/rad^2", gt=0)

    def error(self, state: RobotState) -> np.ndarray:
        """(3,) ``e = log3(R_world_ee R_goal^T)``, world frame [rad]."""
        return log3(state.R_world_ee @ self.R_world_goal.T)

    def angle(self, state: RobotState) -> float:
        """Angle between the goal frame and the goal orientation [rad]."""
        return float(np.linalg.norm(self.error(state)))

    def value(self, state: RobotState, prox: Proximity) -> float:
        """See :meth:`Field.value`."""
        e = self.error(state)
        return 0.5 * self.k_ori * float(e @ e)

    def terms(self, state: RobotState, prox: Proximity, full: bool = False) -> Terms:
        """See :meth:`Field.terms`."""
        e = self.error(state)
        k = self.k_ori
        jw = state.ee_angular_jacobian()
        if not full:
            return Terms(0.5 * k * float(e @ e), jw[None], (k * e)[None], k * np.eye(3)[None])
        # d(J_w^T e)/dq = J_w^T J_l^{-1}(e) J_w + e . dJ_w/dq, with dw_b/dq_a = w_a x w_b
        # for a before b on the chain. The skew part -[e]x / 2 of J_l^{-1} and that term
        # add up to 0.5 k T[min(a, b), max(a, b)], T[a, b] = e . (w_a x w_b): symmetric.
        t = -jw.T @ (_skew(e) @ jw)  # e . (w_a x w_b) = -w_a . (e x w_b)
        upper = np.triu(t, 1)
        curvature = 0.5 * k * (upper + upper.T)
        return Terms(
            0.5 * k * float(e @ e),
            jw[None],
            (k * e)[None],
            (k * _sym_left_jacobian_inverse(e))[None],
            curvature,
        )
