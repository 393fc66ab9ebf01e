"""Steps, step policies and the run loop."""

from newtonapf.solver.newton import Damping, NewtonStep, newton_step
from newtonapf.solver.run import PlanResult, SolverSettings, solve

__all__ = ["Damping", "NewtonStep", "PlanResult", "SolverSettings", "newton_step", "solve"]
