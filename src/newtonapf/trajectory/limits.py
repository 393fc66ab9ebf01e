"""Joint velocity and acceleration limits of a timed plan: the controller's own.

A timed plan keeps the same limits as the controller (:mod:`newtonapf.control.limits`):
velocity from the URDF, acceleration and jerk from the maker's data or documented
defaults, and a scene's ``control.max_joint_velocity`` / ``control.max_joint_acceleration``
in their place. The time law is second order: it uses velocity and acceleration only.
"""

from newtonapf.control.limits import JointLimits, default_limits, resolve_limits

__all__ = ["JointLimits", "default_limits", "resolve_limits"]
