"""The command law: the method's direction as a displacement target, tracked with a gain.

The tick's raw direction ``d`` (Newton's ``-(H + lambda I)^-1 g``, the local model's
minimiser; ``-g``; or the heavy ball's ``beta dq_prev - g``) is the displacement the
potential asks for. The commanded joint velocity tracks it,

    v_target = gain * d,

scaled uniformly when a joint would exceed its speed limit (the direction is kept). At
the goal ``d`` vanishes continuously, so the command goes to zero with it: near an
equilibrium the law is the linear flow ``qdot = -gain (q - q*)`` (Newton on the
attraction), which a jerk-limited generator follows without overshoot for
``gain * dt << 1`` (see docs/control.md). No bang-bang: a tick runs at full speed only
when the target displacement is at least ``v_max / gain`` away.

A joint close to a limit and moving toward it is held to the speed from which it can
brake before the limit (``braking_speed``); the tick's check proves it exactly.
"""

from __future__ import annotations

import numpy as np

DEFAULT_GAIN = 5.0
"""Tracking gain ``control.gain`` [1/s]: the error of a position goal decays as
``exp(-gain t)`` once the arm is off its speed limits, so 5 1/s takes a 0.5 m error to
1 cm in about 0.8 s, and a 1 kHz (100 Hz) tick moves 0.5 % (5 %) of the remaining way."""


def scale_to_limits(v: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """``v`` scaled uniformly so that no joint exceeds its bound (the direction is kept).

    Args:
        v: (nq,) joint velocities [rad/s].
        vmax: (nq,) speed limits [rad/s], > 0.
    """
    ratio = float(np.max(np.abs(v) / vmax)) if v.size else 0.0
    return v / ratio if ratio > 1.0 else v


def full_speed(d: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """``d`` scaled so that its fastest joint is exactly at its bound; zeros for d = 0."""
    ratio = float(np.max(np.abs(d) / vmax)) if d.size else 0.0
    return d / ratio if ratio > 0.0 else np.zeros_like(d)


def braking_speed(room: np.ndarray, amax: np.ndarray, jmax: np.ndarray) -> np.ndarray:
    """(nq,) the speed [rad/s] from which a joint at rest acceleration brakes within ``room``.

    From speed v with zero acceleration, the jerk-limited stop takes
    ``v^2 / (2 amax) + v amax / (2 jmax)`` for ``v >= amax^2 / jmax`` (the acceleration
    reaches its limit), ``sqrt(v^3 / jmax)`` below; this solves that for v, exactly.
    ``room <= 0`` gives 0.
    """
    r = np.maximum(room, 0.0)
    big = amax * (np.sqrt((amax / (2.0 * jmax)) ** 2 + 2.0 * r / amax) - amax / (2.0 * jmax))
    small = np.cbrt(r * r * jmax)
    return np.where(small < amax * amax / jmax, small, big)


class TrackingLaw:
    """``v_target = gain * d`` within the speed limits, and braking room at the joint limits.

    Args:
        gain: Tracking gain [1/s], > 0.
        vmax: (nq,) joint speed limits [rad/s].
    """

    def __init__(self, gain: float, vmax: np.ndarray) -> None:
        self.gain = float(gain)
        self.vmax = np.asarray(vmax, dtype=float)

    def target(self, d: np.ndarray) -> np.ndarray:
        """(nq,) the target joint velocity [rad/s] for the displacement target ``d`` [rad]."""
        return scale_to_limits(self.gain * d, self.vmax)
