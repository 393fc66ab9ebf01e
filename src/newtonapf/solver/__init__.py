"""Steps, step policies and the run loop."""

# The global fallback registers itself with solve (solver.run.GLOBAL_FALLBACKS): the
# planner imports the solver, so the solver's run loop cannot import the planner.
from newtonapf.planning import fallback as _fallback  # noqa: F401
from newtonapf.solver.newton import Damping, NewtonStep, newton_step
from newtonapf.solver.run import PlanResult, SolverSettings, solve

__all__ = ["Damping", "NewtonStep", "PlanResult", "SolverSettings", "newton_step", "solve"]
