"""Real-time reactive control: one safe, smooth, limit-respecting command per control tick."""

from newtonapf.control.controller import LAWS, Command, Controller, TickReport
from newtonapf.control.law import DEFAULT_GAIN, TrackingLaw
from newtonapf.control.limits import JointLimits, default_limits, default_velocity_limits
from newtonapf.control.velocity import VelocityStep

__all__ = [
    "DEFAULT_GAIN",
    "LAWS",
    "Command",
    "Controller",
    "JointLimits",
    "TickReport",
    "TrackingLaw",
    "VelocityStep",
    "default_limits",
    "default_velocity_limits",
]
