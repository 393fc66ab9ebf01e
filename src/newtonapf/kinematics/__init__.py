"""Kinematic backends. Fields and solvers see only :class:`RobotState`."""

from newtonapf.kinematics.base import Robot, RobotState
from newtonapf.kinematics.planar import PlanarChain

__all__ = ["PlanarChain", "Robot", "RobotState"]
