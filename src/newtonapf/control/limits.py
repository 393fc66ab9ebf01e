"""Joint velocity, acceleration and jerk limits: the robot's own, or the scene's.

Every command of the controller stays within these (see :mod:`newtonapf.control.otg`).
Where they come from:

- velocity: the URDF's ``<limit velocity=...>`` (the Panda: 2.175 rad/s for joints 1-4 and
  2.61 rad/s for 5-7; the iiwa14: 85-135 deg/s), else :data:`DEFAULT_VELOCITY`;
- acceleration and jerk: the maker's data where it publishes them (Franka's datasheet for
  the Panda), else documented defaults (:data:`MAKER_LIMITS`, :data:`DEFAULT_ACCELERATION`,
  :data:`DEFAULT_JERK`);
- a scene's ``control.max_joint_velocity``, ``control.max_joint_acceleration`` and
  ``control.max_joint_jerk`` (one number or one per joint) override them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError
from newtonapf.kinematics.base import Robot

DEFAULT_VELOCITY = 1.0
"""Joint speed limit [rad/s] of robots whose model gives none (planar and chain robots)."""

DEFAULT_ACCELERATION = 10.0
"""Joint acceleration limit [rad/s^2] of robots without maker's data (planar and chain
robots): of the order of the Panda's (7.5-20), so a planar paper arm at 1 rad/s reaches
full speed in 0.1 s."""

DEFAULT_JERK = 5000.0
"""Joint jerk limit [rad/s^3] of robots without maker's data: the middle of the Panda's
3750-10000, so full acceleration is reached in 2 ms."""

MAKER_LIMITS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # Franka Emika Panda, from the maker's datasheet ("Robot and interface
    # specifications"): joint acceleration [rad/s^2] and jerk [rad/s^3] limits.
    "panda": (
        (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
    ),
    # KUKA LBR iiwa 14 R820: KUKA publishes no joint acceleration or jerk limits. These
    # are our defaults: 10 rad/s^2 (the value used for the iiwa14 by the velocity-aware
    # safety measurements) and the Panda's smallest jerk, 5000 rad/s^3, on every joint.
    "iiwa14": ((10.0,) * 7, (5000.0,) * 7),
}
"""Per shipped robot (by URDF robot name): (acceleration, jerk) per joint."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint bounds on the commanded motion.

    Attributes:
        velocity: (nq,) speed limits [rad/s], > 0.
        acceleration: (nq,) acceleration limits [rad/s^2], > 0.
        jerk: (nq,) jerk limits [rad/s^3], > 0.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def as_dict(self) -> dict[str, list[float]]:
        """The limits as JSON-able lists (the summary's ``limits``)."""
        return {"velocity": [float(x) for x in self.velocity],
                "acceleration": [float(x) for x in self.acceleration],
                "jerk": [float(x) for x in self.jerk]}


def per_joint(value: float | np.ndarray | None, nq: int, key: str, unit: str) -> np.ndarray | None:
    """A scalar or (nq,) positive limit as an (nq,) array; None stays None.

    Raises:
        InputError: On a wrong length, a non-finite value or a value <= 0, naming ``key``.
    """
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(nq, float(a))
    if a.shape != (nq,):
        raise InputError(key, f"must be one number or {nq} numbers [{unit}], got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise InputError(key, f"must be finite numbers > 0 [{unit}], got {a.tolist()}")
    return a


def default_velocity_limits(robot: Robot) -> np.ndarray:
    """(nq,) the robot's own joint speed limits [rad/s]: the URDF's, else 1 rad/s."""
    v = getattr(robot, "velocity_limit", None)
    out = np.full(robot.nq, DEFAULT_VELOCITY)
    if v is not None:
        v = np.asarray(v, dtype=float)
        ok = np.isfinite(v) & (v > 0)
        out[ok] = v[ok]
    return out


def default_limits(robot: Robot) -> JointLimits:
    """The robot's own limits: velocity from its model, acceleration and jerk from the maker.

    A shipped robot is recognised by its URDF name (``panda``, ``iiwa14``) when its joint
    count matches; every other robot gets :data:`DEFAULT_ACCELERATION` and
    :data:`DEFAULT_JERK`.
    """
    nq = robot.nq
    maker = MAKER_LIMITS.get(str(getattr(robot, "name", "")))
    if maker is not None and len(maker[0]) == nq:
        acc, jerk = np.array(maker[0]), np.array(maker[1])
    else:
        acc, jerk = np.full(nq, DEFAULT_ACCELERATION), np.full(nq, DEFAULT_JERK)
    return JointLimits(default_velocity_limits(robot), acc, jerk)


def resolve_limits(
    robot: Robot,
    velocity: float | np.ndarray | None = None,
    acceleration: float | np.ndarray | None = None,
    jerk: float | np.ndarray | None = None,
) -> JointLimits:
    """The robot's limits with any given override (one number or (nq,)) in their place.

    Raises:
        InputError: On an invalid override, naming its ``control.*`` key.
    """
    base = default_limits(robot)
    nq = robot.nq
    v = per_joint(velocity, nq, "control.max_joint_velocity", "rad/s")
    a = per_joint(acceleration, nq, "control.max_joint_acceleration", "rad/s^2")
    j = per_joint(jerk, nq, "control.max_joint_jerk", "rad/s^3")
    return JointLimits(base.velocity if v is None else v, base.acceleration if a is None else a,
                       base.jerk if j is None else j)
