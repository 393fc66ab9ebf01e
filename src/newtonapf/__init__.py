"""newtonapf: Newton's method on artificial potential fields for redundant arms.

Implements Safeea, Bearee and Neto, "Collision Avoidance of Redundant Robotic
Manipulators Using Newton's Method" (J. Intell. Robot. Syst., 2020).
"""

from newtonapf.errors import (
    CollisionAtStartError,
    InputError,
    NewtonAPFError,
    UnknownNameError,
    UnreachableGoalError,
)
from newtonapf.problem import Problem
from newtonapf.solver import Damping, PlanResult, SolverSettings, solve

__version__ = "0.1.0"

__all__ = [
    "CollisionAtStartError",
    "Damping",
    "InputError",
    "NewtonAPFError",
    "PlanResult",
    "Problem",
    "SolverSettings",
    "UnknownNameError",
    "UnreachableGoalError",
    "solve",
]
