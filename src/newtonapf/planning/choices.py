"""The global fallback's names, and whether OMPL is there (no OMPL import here).

This module is a leaf: :mod:`newtonapf.solver.run` validates ``solver.fallback`` and
``solver.global_planner`` with it, so it must import nothing that imports the solver.
"""

from __future__ import annotations

import importlib.util

from newtonapf.errors import InputError

FALLBACKS = ("none", "ompl")
"""``solver.fallback``: no fallback, or OMPL in configuration space when the field stalls."""

PLANNERS = ("rrtconnect", "bitstar", "aorrtc", "prm")
"""``solver.global_planner``: the OMPL planner of the fallback."""

EXTRA = "planning"
"""The pip extra that installs OMPL: ``pip install 'newtonapf[planning]'``."""


def ompl_available() -> bool:
    """Whether the ``ompl`` Python package (OMPL 2.x bindings) can be imported."""
    try:
        return importlib.util.find_spec("ompl") is not None
    except (ImportError, ValueError):  # a broken install, or sys.modules["ompl"] = None
        return False


def require_ompl(key: str = "solver.fallback") -> None:
    """Raise one line naming the extra when OMPL is not installed.

    Args:
        key: The key that asked for OMPL, named in the message.

    Raises:
        InputError: When ``ompl`` cannot be found.
    """
    if not ompl_available():
        raise InputError(
            key, f"'ompl' needs OMPL, which is not installed: pip install 'newtonapf[{EXTRA}]'"
        )
