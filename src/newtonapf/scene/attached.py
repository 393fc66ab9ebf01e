"""``[[robot.attached]]``: tools and held objects rigid with a frame of a spatial robot.

Each entry is one shape, as obstacles give it, in an object frame placed at
``position`` / ``orientation`` in the robot frame ``frame``; it becomes one more link
capsule (:meth:`~newtonapf.kinematics.pinocchio_robot.PinocchioRobot.attach`). See
docs/scenes.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.errors import InputError, keyed
from newtonapf.fields.orientation import quaternion_to_matrix
from newtonapf.geometry.shapes import Box, Capsule, Sphere
from newtonapf.kinematics.attachments import KEY, pose_from
from newtonapf.kinematics.base import Robot
from newtonapf.scene import schema

COMMON_KEYS = ("type", "frame", "name", "position", "orientation")
"""Keys of every attachment."""

TYPE_KEYS = {"sphere": ("radius",), "capsule": ("a", "b", "radius"), "box": ("size",)}
"""Each shape type's own keys."""

_WHAT = {"frame": "a frame of the robot", "type": "one of " + ", ".join(TYPE_KEYS),
         "radius": "a number > 0 [m]", "a": "3 numbers [m]", "b": "3 numbers [m]",
         "size": "3 side lengths > 0 [m]"}


def _entry(t: Any, key: str) -> tuple[str, Any, np.ndarray, str | None, dict[str, Any]]:
    """(frame, shape, T_frame_object, name, config) of one entry, checked."""
    if not isinstance(t, Mapping):
        raise InputError(key, f"must be a table, got {schema.describe(t)}")
    if "type" not in t:
        raise InputError(f"{key}.type", f"is required; one of {', '.join(TYPE_KEYS)}")
    kind = schema.choice(t["type"], f"{key}.type", TYPE_KEYS)
    own = TYPE_KEYS[kind]
    t = schema.table(t, key, (*COMMON_KEYS, *own), required=("frame", "type", *own),
                     what=_WHAT)
    frame = t["frame"]
    if not isinstance(frame, str):
        raise InputError(f"{key}.frame", f"must be a string, got {schema.describe(frame)}")
    name = t.get("name")
    if name is not None and not isinstance(name, str):
        raise InputError(f"{key}.name", f"must be a string, got {schema.describe(name)}")
    position = schema.vector(t.get("position", [0.0, 0.0, 0.0]), f"{key}.position", 3, "m")
    q = schema.vector(t.get("orientation", [1.0, 0.0, 0.0, 0.0]), f"{key}.orientation", 4)
    with keyed({"goal.orientation": f"{key}.orientation"}):  # the rotation's rule on the norm
        rot = quaternion_to_matrix(np.array(q))
    config: dict[str, Any] = {"type": kind, "frame": frame, "name": name,
                              "position": position, "orientation": q}
    zero = np.zeros(3)
    if kind == "sphere":
        r = schema.number(t["radius"], f"{key}.radius", "m", gt=0)
        shape: Any = Sphere(zero, r)
        config["radius"] = r
    elif kind == "capsule":
        a = schema.vector(t["a"], f"{key}.a", 3, "m")
        b = schema.vector(t["b"], f"{key}.b", 3, "m")
        r = schema.number(t["radius"], f"{key}.radius", "m", gt=0)
        shape = Capsule(np.array(a), np.array(b), r)
        config.update({"a": a, "b": b, "radius": r})
    else:
        size = schema.vector(t["size"], f"{key}.size", 3, "m", gt=0)
        shape = Box(zero, 0.5 * np.array(size), np.eye(3))
        config["size"] = size
    return frame, shape, pose_from(position, rot), name, config


def build_attached(value: Any, robot: Robot, key: str = "robot.attached") -> list[dict[str, Any]]:
    """Attach every ``[[robot.attached]]`` entry to ``robot``; their validated tables.

    Args:
        value: The array of tables.
        robot: A spatial robot in no world yet.
        key: The dotted key of the array, for messages.

    Raises:
        InputError: One line naming ``robot.attached[k].<key>``: an unknown frame lists
            the robot's frames, a name already taken says so.
    """
    if not isinstance(value, (list, tuple)):
        raise InputError(key, f"must be an array of tables ([[{key}]]), got "
                         f"{schema.describe(value)}")
    out = []
    for k, t in enumerate(value):
        ek = f"{key}[{k}]"
        frame, shape, pose, name, config = _entry(t, ek)
        with keyed({f"{KEY}.frame": f"{ek}.frame", f"{KEY}.name": f"{ek}.name", KEY: ek}):
            config["name"] = robot.attach(frame, shape, pose, name)
        out.append(config)
    return out


__all__ = ["COMMON_KEYS", "TYPE_KEYS", "build_attached"]
