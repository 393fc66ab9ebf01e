"""Potential fields. Each writes value, Cartesian gradient and Hessian at its points."""

from newtonapf.fields.attraction import PositionAttraction
from newtonapf.fields.barrier import Barrier
from newtonapf.fields.field import Field, Terms
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.orientation import OrientationAttraction
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion

__all__ = [
    "Barrier",
    "Field",
    "JointLimitRepulsion",
    "ObstacleRepulsion",
    "OrientationAttraction",
    "PositionAttraction",
    "SelfCollisionRepulsion",
    "Terms",
]
