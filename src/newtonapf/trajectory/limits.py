"""Joint velocity and acceleration limits of a timed plan.

TODO(issue 18): this is a stand-in for ``newtonapf.control.limits.default_limits(robot)
-> JointLimits`` (and its ``resolve_limits``), which the controller's work adds with the
same numbers; once it is on main, import ``JointLimits``, ``default_limits`` and
``resolve_limits`` from there and delete the copies here.

Where the limits come from:

- velocity: the URDF's ``<limit velocity=...>``, else 1 rad/s (planar and chain robots),
  as :func:`newtonapf.control.default_velocity_limits`;
- acceleration: Franka's datasheet for the Panda (15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2);
  10 rad/s^2 on every joint otherwise (the iiwa14, whose maker publishes none, and the
  planar and chain robots);
- jerk (not used by the time law, which is second order): Franka's datasheet for the
  Panda, 5000 rad/s^3 otherwise;
- a scene's ``control.max_joint_velocity`` and ``control.max_joint_acceleration`` (one
  number or one per joint) replace the robot's own, as they do for the controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.control.controller import default_velocity_limits
from newtonapf.errors import InputError
from newtonapf.kinematics.base import Robot

DEFAULT_ACCELERATION = 10.0
"""Joint acceleration limit [rad/s^2] of robots without maker's data."""

DEFAULT_JERK = 5000.0
"""Joint jerk limit [rad/s^3] of robots without maker's data."""

MAKER_LIMITS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # Franka Emika Panda, the maker's datasheet: acceleration [rad/s^2], jerk [rad/s^3].
    "panda": (
        (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
    ),
    # KUKA LBR iiwa 14 R820: KUKA publishes none; these are documented defaults.
    "iiwa14": ((10.0,) * 7, (5000.0,) * 7),
}
"""Per shipped robot (by URDF robot name): (acceleration, jerk) per joint."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint bounds on a motion.

    Attributes:
        velocity: (nq,) speed limits [rad/s], > 0.
        acceleration: (nq,) acceleration limits [rad/s^2], > 0.
        jerk: (nq,) jerk limits [rad/s^3], > 0.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


def default_limits(robot: Robot) -> JointLimits:
    """The robot's own limits (stand-in, see the module's TODO).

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


def resolve_limits(
    robot: Robot,
    velocity: float | np.ndarray | None = None,
    acceleration: float | np.ndarray | None = None,
    jerk: float | np.ndarray | None = None,
) -> JointLimits:
    """The robot's limits with any given override (one number or (nq,)) in their place.

    The scene's ``control.max_joint_velocity``, ``control.max_joint_acceleration`` (and
    ``control.max_joint_jerk``) are the overrides.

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
