"""Scene keys for moving obstacles and the ``[control]`` table.

An obstacle moves with a constant velocity or along a path, never both:

- ``obstacles[i].velocity = [vx, vy(, vz)]`` [m/s], from its pose at t = 0;
- ``obstacles[i].path = [[t, x, y(, z)], ...]`` [s, m], piecewise-linear waypoints of its
  reference point (the centre of a circle, sphere or box, the midpoint of a capsule's
  ``a``-``b``, a mesh's ``position``); the path replaces the key that gives that point,
  and a capsule's ``a`` and ``b`` move together. Times start at 0 and strictly increase;
  the last waypoint is held after its time;
- ``obstacles[i].loop = true`` repeats the path with its last time as the period (the
  last waypoint must equal the first).

A half-space cannot move. :func:`split_motion` takes these keys out of an obstacle
table before its type's builder sees it, so every obstacle type gets motion the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from newtonapf.control.controller import FILTERS, LAWS
from newtonapf.control.filter import DEFAULT_HORIZON
from newtonapf.control.law import DEFAULT_GAIN
from newtonapf.control.motion import ConstantVelocity, Motion, PathMotion
from newtonapf.control.route import DEFAULT_STALL_TIME
from newtonapf.errors import InputError
from newtonapf.scene import schema

MOTION_KEYS = ("velocity", "path", "loop")
"""Obstacle keys that describe motion."""

REFERENCE_KEY = {"circle": "center", "sphere": "center", "box": "center", "mesh": "position"}
"""The key that a path replaces, per obstacle type (capsules move ``a`` and ``b``)."""

STATIC_TYPES = ("halfspace", "points")
"""Obstacle types that cannot move (no motion keys)."""


def motion_keys(kind: str) -> tuple[str, ...]:
    """The motion keys an obstacle of type ``kind`` accepts besides its type's own."""
    return () if kind in STATIC_TYPES else MOTION_KEYS


CONTROL_KEYS = ("rate", "duration", "max_joint_velocity", "max_joint_acceleration",
                "max_joint_jerk", "hold", "gain", "horizon", "law", "filter", "stall_time")
"""Keys of the ``[control]`` table."""


@dataclass(frozen=True)
class MotionSpec:
    """One obstacle's motion as parsed from its table.

    Attributes:
        velocity: (d,) constant velocity [m/s], or None.
        times: (K,) path waypoint times [s], or None.
        points: (K, d) path waypoints [m], or None.
        loop: Whether the path repeats.
    """

    velocity: list[float] | None = None
    times: list[float] | None = None
    points: list[list[float]] | None = None
    loop: bool = False

    def motion(self, start: np.ndarray, key: str) -> Motion:
        """The motion, for an obstacle whose reference point at t = 0 is ``start``."""
        if self.velocity is not None:
            return ConstantVelocity(np.asarray(start, float), np.asarray(self.velocity, float))
        return PathMotion(np.array(self.times), np.array(self.points), self.loop, f"{key}.path")

    def config(self) -> dict[str, Any]:
        """The keys as they would be written back to a scene."""
        if self.velocity is not None:
            return {"velocity": list(self.velocity)}
        return {"path": [[t, *p] for t, p in zip(self.times, self.points, strict=True)],
                "loop": self.loop}


def split_motion(
    t: Mapping[str, Any], key: str, kind: str, dim: int
) -> tuple[dict[str, Any], MotionSpec | None]:
    """The obstacle table without its motion keys, and its motion (None when static).

    A path fills in the reference key (``center``/``position``, or for a capsule shifts
    ``a`` and ``b``) with its first waypoint, so the type's builder sees a static
    obstacle at its place at t = 0.

    Raises:
        InputError: On both ``velocity`` and ``path``, ``loop`` without a path, a path
            together with the key it replaces, a moving half-space, or malformed values.
    """
    rest = {k: v for k, v in t.items() if k not in MOTION_KEYS}
    if not any(k in t for k in MOTION_KEYS):
        return rest, None
    if kind in STATIC_TYPES:
        name = next(k for k in MOTION_KEYS if k in t)
        what = ("a half-space cannot move" if kind == "halfspace" else
                "a point cloud cannot move (World.update_points replaces its points)")
        raise InputError(f"{key}.{name}", what)
    if "velocity" in t and "path" in t:
        raise InputError(f"{key}.path", "give either velocity or path, not both")
    if "loop" in t and "path" not in t:
        raise InputError(f"{key}.loop", "needs a path")
    if "velocity" in t:
        v = schema.vector(t["velocity"], f"{key}.velocity", dim, "m/s")
        return rest, MotionSpec(velocity=v)
    loop = schema.boolean(t.get("loop", False), f"{key}.loop")
    raw = t["path"]
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{key}.path", f"must be an array of [t, {_coords(dim)}] waypoints")
    rows = [schema.vector(w, f"{key}.path[{i}]", dim + 1, "s, m") for i, w in enumerate(raw)]
    times = [r[0] for r in rows]
    points = [r[1:] for r in rows]
    spec = MotionSpec(times=times, points=points, loop=loop)
    spec.motion(np.zeros(dim), key)  # times, ordering and the loop's ends
    ref = REFERENCE_KEY.get(kind)
    if ref is not None:
        if ref in t:
            raise InputError(f"{key}.{ref}", f"is given by path; leave out one of {ref} and path")
        rest[ref] = list(points[0])
    elif kind == "capsule" and "a" in t and "b" in t:
        a = schema.vector(t["a"], f"{key}.a", dim, "m")
        b = schema.vector(t["b"], f"{key}.b", dim, "m")
        shift = np.asarray(points[0]) - 0.5 * (np.asarray(a) + np.asarray(b))
        rest["a"] = (np.asarray(a) + shift).tolist()
        rest["b"] = (np.asarray(b) + shift).tolist()
    return rest, spec


def _coords(dim: int) -> str:
    return "x, y" if dim == 2 else "x, y, z"


@dataclass(frozen=True)
class ControlSettings:
    """The ``[control]`` table.

    Attributes:
        rate: Control rate [Hz].
        duration: Simulated time [s].
        max_joint_velocity: Joint speed limit(s) [rad/s]; None for the robot's own.
        max_joint_acceleration: Acceleration limit(s) [rad/s^2]; None for the robot's own
            (the maker's data, see :mod:`newtonapf.control.limits`).
        max_joint_jerk: Jerk limit(s) [rad/s^3]; None for the robot's own.
        hold: Run the whole duration after reaching the goal, holding it.
        gain: The command law's tracking gain [1/s].
        horizon: The safety filter's prediction horizon for moving obstacles [s].
        law: ``tracking`` (the default) or ``legacy`` (the law before it, a baseline).
        filter: ``barrier`` (the velocity-aware safety filter, the default) or ``none``.
        stall_time: With ``solver.fallback = "ompl"``, time without progress toward the
            goal after which a global route is planned in the background [s].
    """

    rate: float = 1000.0
    duration: float = 10.0
    max_joint_velocity: float | list[float] | None = None
    max_joint_acceleration: float | list[float] | None = None
    max_joint_jerk: float | list[float] | None = None
    hold: bool = False
    gain: float = DEFAULT_GAIN
    horizon: float = DEFAULT_HORIZON
    law: str = "tracking"
    filter: str = "barrier"
    stall_time: float = DEFAULT_STALL_TIME


def check_control(value: Any, nq: int) -> ControlSettings:
    """The ``[control]`` table, validated (absent keys take their defaults)."""
    t = schema.table(value, "control", CONTROL_KEYS)
    out: dict[str, Any] = {}
    if "rate" in t:
        out["rate"] = schema.number(t["rate"], "control.rate", "Hz", gt=0)
    if "duration" in t:
        out["duration"] = schema.number(t["duration"], "control.duration", "s", gt=0)
    units = {"max_joint_velocity": "rad/s", "max_joint_acceleration": "rad/s^2",
             "max_joint_jerk": "rad/s^3"}
    for name, unit in units.items():
        if name in t:
            out[name] = schema.scalar_or_vector(t[name], f"control.{name}", nq, unit, gt=0)
    if "hold" in t:
        out["hold"] = schema.boolean(t["hold"], "control.hold")
    if "gain" in t:
        out["gain"] = schema.number(t["gain"], "control.gain", "1/s", gt=0)
    if "horizon" in t:
        out["horizon"] = schema.number(t["horizon"], "control.horizon", "s", ge=0)
    if "stall_time" in t:
        out["stall_time"] = schema.number(t["stall_time"], "control.stall_time", "s", gt=0)
    for name, choices in (("law", LAWS), ("filter", FILTERS)):
        if name in t:
            out[name] = schema.choice(t[name], f"control.{name}", choices)
    return ControlSettings(**out)
