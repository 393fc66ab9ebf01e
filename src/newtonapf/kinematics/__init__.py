"""Kinematic backends. Fields and solvers see only :class:`RobotState`.

``PinocchioRobot`` and ``spatial_chain`` need the ``spatial`` extra (pinocchio) and
are imported on first use.
"""

from typing import Any

from newtonapf.kinematics.attachments import Attachment
from newtonapf.kinematics.base import OrientedState, Robot, RobotState
from newtonapf.kinematics.planar import PlanarChain

__all__ = ["Attachment", "OrientedState", "PinocchioRobot", "PlanarChain", "Robot", "RobotState",
           "spatial_chain"]


def __getattr__(name: str) -> Any:
    if name == "PinocchioRobot":
        from newtonapf.kinematics.pinocchio_robot import PinocchioRobot

        return PinocchioRobot
    if name == "spatial_chain":
        from newtonapf.kinematics.chain import spatial_chain

        return spatial_chain
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
