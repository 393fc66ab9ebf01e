"""Executable trajectories: a plan's verified path timed under joint limits.

``time_parameterize(problem, result.q, limits, dt)`` gives a :class:`Trajectory` (``t``,
``q``, ``qd``, ``qdd`` every ``dt``), time-optimal by toppra along the verified path with
its corners rounded within a tolerance, every segment between samples proven clear by
the continuous check. docs/trajectories.md describes the format and the guarantees.
"""

from newtonapf.trajectory.formats import (
    FORMATS,
    joint_names,
    joint_trajectory,
    write_csv,
    write_joint_trajectory,
    write_trajectory,
)
from newtonapf.trajectory.limits import JointLimits, default_limits, resolve_limits
from newtonapf.trajectory.retime import (
    PATH_TOLERANCE,
    Trajectory,
    scene_trajectory,
    time_parameterize,
)
from newtonapf.trajectory.timing import TrajectoryError

__all__ = [
    "FORMATS",
    "PATH_TOLERANCE",
    "JointLimits",
    "Trajectory",
    "TrajectoryError",
    "default_limits",
    "joint_names",
    "joint_trajectory",
    "resolve_limits",
    "scene_trajectory",
    "time_parameterize",
    "write_csv",
    "write_joint_trajectory",
    "write_trajectory",
]
