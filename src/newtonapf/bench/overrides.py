"""Scene overrides by dotted key: ``{"solver.method": "gd"}`` applied to a scene table.

A dotted key walks the scene's nested tables; a segment that is an integer indexes an
array (``obstacles.0.radius``). Missing tables on the way are created, so
``"solver.method"`` works on a scene with no ``[solver]`` table. The scene loader checks
the result: an override never bypasses validation.

Keys under ``bench.`` are not scene keys but settings of the run itself
(:data:`RUN_KEYS`, :data:`ALPHA_SCALE`); :func:`split_run_keys` takes them out before the
scene is built, and :func:`run_table` applies both kinds.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.scene.schema import TOP_KEYS

RUN_PREFIX = "bench"
"""First segment of the keys that set the run, not the scene."""

MODES = ("plan", "control", "ompl")
"""``bench.mode``: solve offline with the planner, run the controller in simulated time,
or plan with OMPL alone (the global fallback's planner from the start, with OMPL's
simplifier and no field: the fallback's peer, see ``docs/planning.md``)."""

RUN_KEYS = {"bench.mode": MODES}
"""The ``bench.`` keys that take one of a list of values, and those values."""

ALPHA_SCALE = "bench.alpha_scale"
"""A factor > 0 on the run's ``solver.alpha`` [rad]: the scene's after the other
overrides, else the solver's default. One grid over it moves the alphas of scenes that
set their own by one factor and keeps their ratios (``suites/paper_table4.toml``: the
paper's rows, whose gradient-descent and momentum alphas are Newton's halved and
quartered)."""


def check_key(key: Any, where: str) -> str:
    """Check that an override key is a dotted path into a scene (or a ``bench.`` key).

    Args:
        key: The key as written, e.g. ``"solver.method"``.
        where: Its place in the suite file, for messages, e.g. ``'variants[1]."solver.method"'``.

    Returns:
        The key.

    Raises:
        InputError: On an empty segment.
        UnknownNameError: When the first segment is not a scene's top-level key, or a
            ``bench.`` key is not one of :data:`RUN_KEYS`.
    """
    parts = str(key).split(".")
    if any(p == "" for p in parts):
        raise InputError(where, f"{key!r} is not a dotted key (an empty segment)")
    if parts[0] == RUN_PREFIX:
        if key not in RUN_KEYS and key != ALPHA_SCALE:
            raise UnknownNameError(where, str(key), (*RUN_KEYS, ALPHA_SCALE))
        return str(key)
    if parts[0] not in TOP_KEYS:
        raise UnknownNameError(where, parts[0], (*TOP_KEYS, RUN_PREFIX))
    return str(key)


def split_run_keys(overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(scene overrides, run settings)``: the ``bench.`` keys taken out, prefix dropped."""
    scene, run = {}, {}
    for k, v in overrides.items():
        if k.split(".", 1)[0] == RUN_PREFIX:
            run[k.split(".", 1)[1]] = v
        else:
            scene[k] = v
    return scene, run


def apply_overrides(scene: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of ``scene`` with each dotted key set to its value.

    Args:
        scene: A scene table, as TOML parses it.
        overrides: Dotted key -> value; ``bench.`` keys must have been split off.

    Returns:
        The new table; ``scene`` is unchanged.

    Raises:
        InputError: When a key runs through a value that is not a table or array, or
            indexes an array out of range (the key is named).
    """
    out = copy.deepcopy(dict(scene))
    for key, value in overrides.items():
        parts = key.split(".")
        node: Any = out
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise InputError(key, f"{'.'.join(parts[:depth])} has {len(node)} "
                                          f"entries; {part!r} is not an index into it")
                if last:
                    node[int(part)] = copy.deepcopy(value)
                else:
                    node = node[int(part)]
            elif isinstance(node, dict):
                if last:
                    node[part] = copy.deepcopy(value)
                else:
                    node = node.setdefault(part, {})
            else:
                raise InputError(key, f"{'.'.join(parts[:depth])} is not a table")
    return out


def run_table(scene: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The scene table a run builds: its scene overrides, then :data:`ALPHA_SCALE`.

    Args:
        scene: The drawn scene table.
        overrides: The run's overrides, ``bench.`` keys included.

    Returns:
        A new table; ``scene`` is unchanged.

    Raises:
        InputError: As :func:`apply_overrides`.
    """
    scene_keys, run_keys = split_run_keys(overrides)
    out = apply_overrides(scene, scene_keys)
    scale = run_keys.get(ALPHA_SCALE.split(".", 1)[1])
    if scale is not None:
        from newtonapf.solver.run import SolverSettings

        solver = out.get("solver")
        if not isinstance(solver, dict):
            solver = out["solver"] = {}
        alpha = solver.get("alpha", SolverSettings.alpha)
        if isinstance(alpha, (int, float)) and not isinstance(alpha, bool):
            solver["alpha"] = float(alpha) * float(scale)
    return out
