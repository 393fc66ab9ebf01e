"""Real-time reactive control: one safe damped Newton step per control tick."""

from newtonapf.control.controller import Controller, TickReport, default_velocity_limits
from newtonapf.control.velocity import VelocityStep

__all__ = ["Controller", "TickReport", "VelocityStep", "default_velocity_limits"]
