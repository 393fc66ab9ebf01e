"""Robots by name: the shipped URDFs, and example-robot-data's when it is installed.

``load_robot("iiwa14")`` and ``load_robot("panda")`` read the URDFs in ``robots/data``.
When the optional package ``example_robot_data`` can be imported, its robots are also
available as ``"erd:<name>"`` (it is not a dependency of newtonapf).
"""

from __future__ import annotations

import importlib
import math
from importlib import resources
from types import ModuleType

import numpy as np

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kinematics.pinocchio_robot import REVOLUTE, PinocchioRobot, pin

SHIPPED = ("iiwa14", "panda")

DEFAULT_EE = {"iiwa14": "iiwa_link_ee", "panda": "panda_hand_tcp"}

# Capsule pairs that overlap at EVERY configuration (checked over 3000 random
# configurations within the limits): the covers of the wrist housings around one joint.
# They can never be separated, so checking them would refuse every start.
DEFAULT_ALLOWED = {
    # Capsule covers that touch, or stay inside the default self-collision band
    # (rho1 = 0.05 m), at every configuration (3000 random samples): their repulsion
    # would never switch off and would hold the arm away from goals in open space.
    "iiwa14": (
        ("iiwa_link_5_0", "iiwa_link_7_0"),
        ("iiwa_link_0", "iiwa_link_2"),
        ("iiwa_link_3", "iiwa_link_5"),
    ),
    "panda": (
        ("panda_link3_1", "panda_link5_0"),
        ("panda_link5", "panda_link7"),
        ("panda_link1", "panda_link3"),
    ),
}

HOME = {
    "iiwa14": (0.0, math.pi / 6, 0.0, -math.pi / 2, 0.0, math.pi / 3, 0.0),
    "panda": (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
}
"""Home pose of each shipped robot [rad]: elbow bent, flange pointing down (a scene's
``q0 = "home"``)."""

ERD_PREFIX = "erd:"


def home(name: str) -> np.ndarray:
    """The home pose of a shipped robot, clear of itself and within its limits.

    Args:
        name: One of :data:`SHIPPED`.

    Returns:
        (nq,) joint angles [rad], a new array.

    Raises:
        UnknownNameError: When ``name`` is not a shipped robot.
    """
    if name not in HOME:
        raise UnknownNameError("robot.name", name, HOME)
    return np.array(HOME[name], dtype=float)


def _erd() -> ModuleType | None:
    """The ``example_robot_data`` module, or None when it is not installed."""
    try:
        return importlib.import_module("example_robot_data")
    except ImportError:
        return None


def _erd_names(erd: ModuleType) -> list[str]:
    robots = getattr(erd, "ROBOTS", None)
    return sorted(robots) if isinstance(robots, dict) else []


def available() -> list[str]:
    """Every name :func:`load_robot` accepts now."""
    erd = _erd()
    extra = [ERD_PREFIX + n for n in _erd_names(erd)] if erd is not None else []
    return [*SHIPPED, *extra]


def urdf_path(name: str) -> str:
    """Path of a shipped robot's URDF file.

    Raises:
        UnknownNameError: When ``name`` is not in :data:`SHIPPED`.
    """
    if name not in SHIPPED:
        raise UnknownNameError("robot.name", name, SHIPPED)
    return str(resources.files("newtonapf.robots").joinpath("data", f"{name}.urdf"))


def _lock_unsupported(model, collision_model, q_ref):
    """Lock every joint that is not revolute at ``q_ref`` (a free-flyer base too)."""
    lock = [j for j in range(1, model.njoints) if model.joints[j].shortname() not in REVOLUTE]
    if not lock:
        return model, collision_model
    return pin.buildReducedModel(model, collision_model, lock, q_ref)


def _load_erd(erd: ModuleType, name: str, ee_frame: str | None) -> PinocchioRobot:
    try:
        wrapper = erd.load(name)
    except Exception as exc:  # a data package error of any kind, reported on one line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(
            "robot.name", f"example-robot-data could not load {name!r}: {first}"
        ) from exc
    q_ref = getattr(wrapper, "q0", None)
    if q_ref is None:
        q_ref = pin.neutral(wrapper.model)
    model, cmodel = _lock_unsupported(wrapper.model, wrapper.collision_model, q_ref)
    robot = PinocchioRobot(model, cmodel, ee_frame=ee_frame, name=ERD_PREFIX + name)
    kept = set(model.names)
    robot.locked_joints = tuple(n for n in wrapper.model.names[1:] if n not in kept)
    return robot


def load_robot(name: str, ee_frame: str | None = None) -> PinocchioRobot:
    """A robot by name.

    Shipped robots use their default goal frame (``iiwa_link_ee``, ``panda_hand_tcp``)
    and leave out the capsule pairs in :data:`DEFAULT_ALLOWED`. example-robot-data
    robots (``"erd:<name>"``) have every joint that is not revolute locked at the
    package's reference configuration ``q0`` (a floating base becomes fixed; their names
    are in the robot's ``locked_joints``), and their meshes covered by fitted capsules.

    Args:
        name: One of :data:`SHIPPED`, or ``"erd:<name>"``.
        ee_frame: Goal frame; None for the robot's default (the last link for erd).

    Raises:
        UnknownNameError: On an unknown robot (listing the valid names) or goal frame.
    """
    if name in SHIPPED:
        return PinocchioRobot.from_urdf(
            urdf_path(name),
            ee_frame=DEFAULT_EE[name] if ee_frame is None else ee_frame,
            allowed_pairs=DEFAULT_ALLOWED[name],
        )
    if name.startswith(ERD_PREFIX):
        erd = _erd()
        short = name[len(ERD_PREFIX) :]
        if erd is not None and short in _erd_names(erd):
            return _load_erd(erd, short, ee_frame)
    raise UnknownNameError("robot.name", name, available())


__all__ = [
    "DEFAULT_ALLOWED",
    "DEFAULT_EE",
    "HOME",
    "SHIPPED",
    "available",
    "home",
    "load_robot",
    "urdf_path",
]
