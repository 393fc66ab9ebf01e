"""Argument checks, written once: constructors use them on their own arguments.

:func:`real` and :func:`array` check one value and name it by its default key
(``robot.link_length``, ``goal.position``); the scene layer renames those keys with
:func:`newtonapf.errors.keyed` and repeats none of the rules. The checks that relate
the parts of a problem, and the scene's checks of its goal and start, are in
:mod:`newtonapf.checks`.

Every failure raises :class:`~newtonapf.errors.InputError` naming a key.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from newtonapf.errors import InputError

# -- argument checks ------------------------------------------------------------------------


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def one_or_n(n: int) -> str:
    """``one number or n numbers`` (just ``one number`` for n = 1), for messages."""
    return "one number" if n == 1 else f"one number or {n} numbers"


def real(
    value: Any,
    key: str,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    finite: bool = True,
) -> float:
    """``value`` as a float: a real number (not a bool, not a string), optionally bounded.

    Args:
        value: The value.
        key: Its key, for the message.
        unit: Unit shown in messages, e.g. ``"m"``.
        gt: Exclusive lower bound.
        ge: Inclusive lower bound.
        finite: Refuse ``nan`` and ``inf``.

    Raises:
        InputError: On anything else.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise InputError(key, f"must be a number{_unit(unit)}, got {type(value).__name__}")
    try:
        v = float(value)
    except OverflowError:  # An integer beyond the float range.
        v = math.inf if value > 0 else -math.inf
    if math.isnan(v) or (finite and math.isinf(v)):
        raise InputError(key, f"must be a finite number{_unit(unit)}, got {v}")
    if gt is not None and not v > gt:
        raise InputError(key, f"must be > {gt:g}{_unit(unit)}, got {v:g}")
    if ge is not None and not v >= ge:
        raise InputError(key, f"must be >= {ge:g}{_unit(unit)}, got {v:g}")
    return v


def array(
    value: Any,
    key: str,
    unit: str = "",
    *,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> np.ndarray:
    """``value`` as a float array, of ``shape`` (None entries match any length).

    Raises:
        InputError: When it is not numeric (strings, booleans, ragged lists), has the
            wrong shape, or holds ``nan`` (or ``inf`` when ``finite``).
    """
    try:
        a = np.asarray(value)
        if a.dtype.kind not in "iuf":
            raise TypeError
        a = a.astype(float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(key, f"must be numbers{_unit(unit)}") from None
    if shape is not None and (
        a.ndim != len(shape)
        or any(n is not None and n != m for n, m in zip(shape, a.shape, strict=True))
    ):
        want = "(" + ", ".join("n" if n is None else str(n) for n in shape) + ")"
        raise InputError(key, f"must have shape {want}, got {a.shape}")
    if np.isnan(a).any() or (finite and not np.isfinite(a).all()):
        raise InputError(key, f"must be finite numbers{_unit(unit)}")
    return a


def check_limit_order(lower: np.ndarray, upper: np.ndarray, key: str) -> None:
    """Refuse joint limits where some lower limit is not below its upper limit.

    Args:
        lower: (nq,) lower limits [rad].
        upper: (nq,) upper limits [rad].
        key: The key the error names.

    Raises:
        InputError: Naming the first such joint (1-based) and both limits.
    """
    bad = np.nonzero(~(np.asarray(lower) < np.asarray(upper)))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(
            key, f"joint {i + 1}: lower limit {lower[i]:g} must be below upper "
            f"limit {upper[i]:g} [rad]",
        )


def check_configuration(problem: Any, q: Any, key: str = "q") -> np.ndarray:
    """``q`` as an (nq,) float array of finite angles [rad] for ``problem``.

    Raises:
        InputError: On a wrong length, a non-number, ``nan`` or ``inf``.
    """
    q = array(q, key, "rad")
    if q.shape != (problem.nq,):
        raise InputError(key, f"has shape {q.shape}, expected ({problem.nq},) angles [rad]")
    if not np.isfinite(q).all():
        raise InputError(key, "must be finite numbers [rad]")
    return q


__all__ = ["array", "check_configuration", "check_limit_order", "one_or_n", "real"]
