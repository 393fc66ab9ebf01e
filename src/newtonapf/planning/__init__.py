"""Global planning in configuration space with OMPL: the fallback for when the field stalls.

Potential fields are fast where they work and stall in local minima where they do not.
This package plans a collision-free joint path with OMPL (PyPI ``ompl``, the
``planning`` extra) when the local run stalls: see ``docs/planning.md``.

- :mod:`~newtonapf.planning.choices`: the names (``solver.fallback``,
  ``solver.global_planner``) and whether OMPL is installed;
- :mod:`~newtonapf.planning.validity`: state and motion validity (the compiled
  clearance, the continuous step check);
- :mod:`~newtonapf.planning.goals`: goal configurations from the attraction alone;
- :mod:`~newtonapf.planning.ompl_query`: one OMPL query, seeded and quiet;
- :mod:`~newtonapf.planning.smoothing`: Newton steps on the path's length energy;
- :mod:`~newtonapf.planning.path`: densify, measure and check joint paths;
- :mod:`~newtonapf.planning.global_plan`: the whole planner, :func:`plan_path`;
- :mod:`~newtonapf.planning.fallback`: the planner's fallback inside ``solve``;
- :mod:`~newtonapf.planning.snapshot` and :mod:`~newtonapf.planning.background`: plan on
  a worker thread in a snapshot of a moving world, for the controller.

The heavy modules load on first use (``newtonapf.solver.run`` imports the names from
here, and the planner imports the solver).
"""

from __future__ import annotations

import importlib
from typing import Any

from newtonapf.planning.choices import EXTRA, FALLBACKS, PLANNERS, ompl_available

_LAZY = {
    "plan_path": "newtonapf.planning.global_plan",
    "GlobalPath": "newtonapf.planning.global_plan",
    "fall_back": "newtonapf.planning.fallback",
    "BackgroundPlanner": "newtonapf.planning.background",
    "PlanFuture": "newtonapf.planning.background",
    "WorldSnapshot": "newtonapf.planning.snapshot",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EXTRA", "FALLBACKS", "PLANNERS", "ompl_available", *_LAZY]
