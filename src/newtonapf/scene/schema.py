"""Validation of scene tables: every bad value fails with one line naming its dotted key.

A scene is a nested table (read from TOML, or built in code). Keys are named by their dotted
path, array elements by a 0-based index: ``obstacles[3].radius``. Every check raises
:class:`~newtonapf.errors.InputError`, or :class:`~newtonapf.errors.UnknownNameError` for a
key or name that is not one of the valid choices (which it lists).

Only the TOML side is checked here: types, finiteness, and the range of a single value
where the message can name the element (``obstacles[6].size[1]``). Rules that relate
values (``rho1 > rho0``, joint-limit order, a chain's radius against its length,
quaternion and normal norms) belong to the constructors; the builders call them under
:func:`newtonapf.errors.keyed`, which names the scene key.

This module validates the sections every scene has (``name``, ``goal``, ``field``,
``solver``) and provides the checks robot and obstacle builders use for their own keys (see
:mod:`newtonapf.scene.build`). It fills in defaults, but only where a default needs nothing
beyond the section itself; gains derived from other values are filled by the builder.

Booleans are never numbers here, although Python treats them as ints, and ``nan``/``inf``
(valid TOML) are rejected wherever a finite value is meant.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from newtonapf.defaults import K_ATT
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.fields.barrier import PROFILES, check_band
from newtonapf.planning.choices import FALLBACKS, PLANNERS
from newtonapf.solver.newton import Damping
from newtonapf.solver.policies import METHODS, POLICIES
from newtonapf.solver.run import SolverSettings

TOP_KEYS = ("name", "robot", "goal", "obstacles", "field", "solver", "control", "allowed")
ALLOWED_KEYS = ("link", "obstacle")
"""Keys of an ``[[allowed]]`` entry (see :mod:`newtonapf.geometry.allowed`)."""
HESSIANS = ("paper", "full")
# SolverSettings fields that are not [solver] keys: damping is the [solver.damping] table,
# tolerance is goal.tolerance.
_NOT_SOLVER_KEYS = ("damping", "tolerance")
_CHOICES = {
    "method": METHODS, "step": POLICIES, "fallback": FALLBACKS, "global_planner": PLANNERS,
}

# Defaults of the [field] tables other than gains: (rho0, rho1). Gains default to
# newtonapf.defaults.default_k_rep, filled in by the builder.
FIELD_DEFAULTS = (0.03, 0.13)
SELF_COLLISION_DEFAULTS = (0.01, 0.05)
JOINT_LIMIT_DEFAULTS = (0.0, 0.15)
GOAL_TOLERANCE = 0.01

_TOML_TYPES = {
    bool: "boolean",
    int: "integer",
    float: "float",
    str: "string",
    list: "array",
    tuple: "array",
    dict: "table",
}


def join(prefix: str, name: str) -> str:
    """The dotted key of ``name`` inside the table at ``prefix`` ("" for the top level)."""
    return f"{prefix}.{name}" if prefix else name


def describe(value: Any) -> str:
    """A value as the user wrote it, with its TOML type: ``string 'abc'``, ``boolean true``."""
    kind = _TOML_TYPES.get(type(value), type(value).__name__)
    if isinstance(value, bool):
        return f"{kind} {'true' if value else 'false'}"
    if isinstance(value, (dict, list, tuple)):
        return kind
    return f"{kind} {value!r}"


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def is_number(value: Any) -> bool:
    """Whether ``value`` is an int or float, and not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def table(
    value: Any,
    key: str,
    allowed: Iterable[str],
    required: Iterable[str] = (),
    what: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Check that ``value`` is a table with only ``allowed`` keys and every ``required`` one.

    Args:
        value: The table.
        key: Its dotted key, "" for the whole scene.
        allowed: The valid keys.
        required: Keys that must be present.
        what: Optional description of each required key's expected value, for the message.

    Returns:
        A shallow copy of the table.
    """
    if not isinstance(value, Mapping):
        raise InputError(key or "scene", f"must be a table, got {describe(value)}")
    allowed = tuple(allowed)
    for name in value:
        if name not in allowed:
            raise UnknownNameError(join(key, str(name)), str(name), allowed)
    for name in required:
        if name not in value:
            expected = f"; expected {what[name]}" if what and name in what else ""
            raise InputError(join(key, name), f"is required{expected}")
    return dict(value)


def number(
    value: Any,
    key: str,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    allow_inf: int = 0,
) -> float:
    """A finite number, optionally bounded below.

    Args:
        value: The value.
        key: Its dotted key.
        unit: Unit shown in messages, e.g. ``"m"``.
        gt: Exclusive lower bound.
        ge: Inclusive lower bound.
        allow_inf: ``+1`` to accept ``+inf``, ``-1`` to accept ``-inf`` (for joint limits
            meaning "no limit"), 0 for neither.
    """
    if not is_number(value):
        raise InputError(key, f"must be a number{_unit(unit)}, got {describe(value)}")
    try:
        v = float(value)
    except OverflowError:  # An integer beyond the float range.
        v = math.inf if value > 0 else -math.inf
    if math.isnan(v) or (math.isinf(v) and math.copysign(1, v) != allow_inf):
        raise InputError(key, f"must be finite{_unit(unit)}, got {v}")
    if gt is not None and not v > gt:
        raise InputError(key, f"must be > {gt:g}{_unit(unit)}, got {v:g}")
    if ge is not None and not v >= ge:
        raise InputError(key, f"must be >= {ge:g}{_unit(unit)}, got {v:g}")
    return v


def integer(value: Any, key: str, *, ge: int | None = None) -> int:
    """An integer (not a float with an integral value, not a bool)."""
    if not isinstance(value, int) or isinstance(value, bool):
        raise InputError(key, f"must be an integer, got {describe(value)}")
    if ge is not None and value < ge:
        raise InputError(key, f"must be an integer >= {ge}, got {value}")
    return value


def boolean(value: Any, key: str) -> bool:
    """A boolean (``true`` or ``false``)."""
    if not isinstance(value, bool):
        raise InputError(key, f"must be true or false, got {describe(value)}")
    return value


def choice(value: Any, key: str, choices: Iterable[str]) -> str:
    """One of the names in ``choices``."""
    choices = tuple(choices)
    if not isinstance(value, str):
        raise InputError(
            key, f"must be a string, one of {', '.join(sorted(choices))}; got {describe(value)}"
        )
    if value not in choices:
        raise UnknownNameError(key, value, choices)
    return value


def vector(
    value: Any,
    key: str,
    n: int,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    allow_inf: int = 0,
) -> list[float]:
    """An array of exactly ``n`` numbers; elements are checked as by :func:`number`."""
    if not isinstance(value, (list, tuple)):
        raise InputError(
            key, f"must be an array of {n} numbers{_unit(unit)}, got {describe(value)}"
        )
    if len(value) != n:
        raise InputError(key, f"must have {n} numbers{_unit(unit)}, got {len(value)}")
    return [
        number(v, f"{key}[{i}]", unit, gt=gt, ge=ge, allow_inf=allow_inf)
        for i, v in enumerate(value)
    ]


def scalar_or_vector(
    value: Any,
    key: str,
    n: int,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    allow_inf: int = 0,
) -> float | list[float]:
    """One number for all ``n`` entries, or an array of ``n`` numbers."""
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise InputError(
                key, f"must be one number or {n} numbers{_unit(unit)}, got {len(value)}"
            )
        return vector(value, key, n, unit, gt=gt, ge=ge, allow_inf=allow_inf)
    if not is_number(value):
        raise InputError(
            key, f"must be one number or {n} numbers{_unit(unit)}, got {describe(value)}"
        )
    return number(value, key, unit, gt=gt, ge=ge, allow_inf=allow_inf)


def check_top(scene: Any, source: str) -> dict[str, Any]:
    """Check the top-level keys and the name; robot and goal are required."""
    if not isinstance(scene, Mapping):
        raise InputError(source, f"a scene must be a table, got {describe(scene)}")
    t = table(
        scene, "", TOP_KEYS, required=("robot", "goal"),
        what={"robot": "a [robot] table", "goal": "a [goal] table"},
    )
    if "name" in t and not isinstance(t["name"], str):
        raise InputError("name", f"must be a string, got {describe(t['name'])}")
    return t


def check_allowed(value: Any) -> list[dict[str, Any]]:
    """The ``[[allowed]]`` entries: each a ``link`` (name or glob) and an ``obstacle``.

    Only the types are checked here; the names are resolved against the robot and the
    obstacles by :func:`newtonapf.geometry.allowed.allowed_mask`.
    """
    if not isinstance(value, list):
        raise InputError("allowed", "must be an array of tables ([[allowed]]), got "
                         f"{describe(value)}")
    out = []
    for k, entry in enumerate(value):
        key = f"allowed[{k}]"
        t = table(entry, key, ALLOWED_KEYS, required=ALLOWED_KEYS,
                  what={"link": "a link name or glob", "obstacle": "an index or a name"})
        if not isinstance(t["link"], str):
            raise InputError(f"{key}.link", f"must be a string, a link name or glob; got "
                             f"{describe(t['link'])}")
        o = t["obstacle"]
        if not (isinstance(o, str) or (isinstance(o, int) and not isinstance(o, bool))):
            raise InputError(f"{key}.obstacle", "must be an obstacle's index (an integer) "
                             f"or name (a string), got {describe(o)}")
        out.append({"link": t["link"], "obstacle": o})
    return out


def check_goal(value: Any, dim: int) -> dict[str, Any]:
    """The ``[goal]`` table: position (required) and tolerance [m]."""
    t = table(
        value, "goal", ("position", "tolerance"), required=("position",),
        what={"position": f"{dim} numbers [m]"},
    )
    return {
        "position": vector(t["position"], "goal.position", dim, "m"),
        "tolerance": number(t.get("tolerance", GOAL_TOLERANCE), "goal.tolerance", "m", gt=0),
    }


def _barrier_table(
    value: Any, key: str, defaults: tuple[float, float], unit: str, gain: str
) -> dict[str, Any]:
    """rho0, rho1 and a gain (None when absent) of one repulsion table."""
    rho0 = number(value.get("rho0", defaults[0]), f"{key}.rho0", unit)
    rho1 = number(value.get("rho1", defaults[1]), f"{key}.rho1", unit)
    # The barrier's own rule, checked here (under the same key) before the gains that
    # depend on the band are filled.
    check_band(rho0, rho1, key, unit)
    k = value.get(gain)
    if k is not None:  # > 0 is the barrier's rule, checked when it is built
        k = number(k, f"{key}.{gain}")
    return {"rho0": rho0, "rho1": rho1, gain: k}


def check_field(value: Any) -> dict[str, Any]:
    """The ``[field]`` table and its ``self_collision`` and ``joint_limits`` sub-tables.

    Gains that are absent are left as None for the builder to fill.
    """
    t = table(
        value, "field",
        ("rho0", "rho1", "k_att", "k_rep", "repulsion", "hessian", "self_collision",
         "joint_limits"),
    )
    out = _barrier_table(t, "field", FIELD_DEFAULTS, "m", "k_rep")
    out["k_att"] = number(t.get("k_att", K_ATT), "field.k_att", "J/m^2", gt=0)
    out["repulsion"] = choice(t.get("repulsion", "paper_c2"), "field.repulsion", PROFILES)
    out["hessian"] = choice(t.get("hessian", "paper"), "field.hessian", HESSIANS)
    for name, defaults, unit in (
        ("self_collision", SELF_COLLISION_DEFAULTS, "m"),
        ("joint_limits", JOINT_LIMIT_DEFAULTS, "rad"),
    ):
        key = f"field.{name}"
        sub = table(t.get(name, {}), key, ("enabled", "rho0", "rho1", "k"))
        out[name] = {
            "enabled": boolean(sub.get("enabled", True), f"{key}.enabled"),
            **_barrier_table(sub, key, defaults, unit, "k"),
        }
    return out


def _defaults(cls: type) -> dict[str, Any]:
    """Default of every field of a dataclass."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def _typed(value: Any, key: str, kind: Any) -> Any:
    """Check a value against a settings field's annotated type."""
    if kind is bool:
        return boolean(value, key)
    if kind is int:
        return integer(value, key)
    if kind is float:
        return number(value, key)
    if kind is str:
        if not isinstance(value, str):
            raise InputError(key, f"must be a string, got {describe(value)}")
        return value
    return value  # A type this schema does not know: the settings class checks it.


def solver_keys() -> dict[str, Any]:
    """The ``[solver]`` keys and their types: the fields of :class:`SolverSettings`."""
    hints = typing.get_type_hints(SolverSettings)
    return {
        f.name: hints.get(f.name)
        for f in dataclasses.fields(SolverSettings)
        if f.name not in _NOT_SOLVER_KEYS
    }


def damping_keys() -> dict[str, Any]:
    """The ``[solver.damping]`` keys and their types: the fields of :class:`Damping`."""
    hints = typing.get_type_hints(Damping)
    return {f.name: hints.get(f.name) for f in dataclasses.fields(Damping)}


def check_solver(value: Any) -> dict[str, Any]:
    """The ``[solver]`` table, every key filled except ``damping``.

    The ``damping`` sub-table keeps only the keys given, which override the step policy's
    default damping.

    Only types are checked here; ranges are checked by :class:`SolverSettings` and
    :class:`Damping` themselves when the builder makes them.
    """
    keys = solver_keys()
    t = table(value, "solver", (*keys, "damping"))
    defaults = _defaults(SolverSettings)
    out: dict[str, Any] = {}
    for name, kind in keys.items():
        key = f"solver.{name}"
        if name not in t and name not in defaults:
            raise InputError(key, "is required")
        v = _typed(t.get(name, defaults.get(name)), key, kind)
        if name in _CHOICES:
            v = choice(v, key, _CHOICES[name])
        out[name] = v
    # Only the keys given: the rest come from the step policy's own default damping,
    # which differs between policies (see newtonapf.solver.run.default_damping).
    dkeys = damping_keys()
    d = table(t.get("damping", {}), "solver.damping", dkeys)
    out["damping"] = {
        name: _typed(v, f"solver.damping.{name}", dkeys[name]) for name, v in d.items()
    }
    return out
