"""Scene families: seeded generators of scene tables for benchmark suites.

A family is a name, its ``[family_params]`` with their defaults and checks, and a draw
function ``draw(rng, params) -> Draw`` that takes all its randomness from ``rng``, so
the same seed gives the same scene table on any machine. A draw returns plain Python
(dict, list, float, int, str, bool), the table :func:`newtonapf.scene.build.scene_from_dict`
builds; the suite loader redraws a table it refuses.

A *fixed* family has no randomness: instead of ``draw`` it has ``pick(index, params)``,
scene ``index`` of a list its parameters name, and ``size(params)``, how many there
are (the ``scenes`` family: named scene files). Nothing is redrawn: a scene the loader
refuses is the suite's mistake.

Parameters that are ranges are written ``[lo, hi]`` (counts: integers, both ends
included); a single number is a fixed value. :meth:`Family.check` turns every range into
its ``[lo, hi]`` form, so a checked table checks again to itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.scene import schema

Checker = Callable[[Any, str], Any]
"""``(value, dotted key) -> checked value``; raises InputError naming the key."""


@dataclass(frozen=True)
class Draw:
    """One drawn scene.

    Attributes:
        scene: The scene table as TOML would parse it, plain Python only.
        meta: Flat scalars describing the draw (``{"n_links": 15, "hard": True, ...}``).
    """

    scene: dict[str, Any]
    meta: dict[str, Any]


@dataclass(frozen=True)
class Family:
    """A scene generator.

    Attributes:
        name: The family's name, the suite's ``family`` key.
        defaults: Every ``[family_params]`` key with its default.
        mode: ``"plan"`` (scenes for the solver) or ``"control"`` (for the controller).
        draw: ``(rng, params) -> Draw``; ``params`` as :meth:`check` returns them. None
            for a fixed family.
        checks: ``[family_params]`` key -> its checker; the same keys as ``defaults``.
        relate: Checks rules between keys of the checked table (``rho1 > rho0``); raises
            InputError naming one of them. None: no such rules.
        pick: A fixed family's ``(index, params) -> Draw``, scene ``index`` (from 0) of
            the ones its ``params`` name; None for a random family.
        size: A fixed family's ``params -> int``, its number of scenes.
    """

    name: str
    defaults: Mapping[str, Any]
    mode: str
    draw: Callable[[np.random.Generator, Mapping[str, Any]], Draw] | None
    checks: Mapping[str, Checker] = field(default_factory=dict)
    relate: Callable[[Mapping[str, Any]], None] | None = None
    pick: Callable[[int, Mapping[str, Any]], Draw] | None = None
    size: Callable[[Mapping[str, Any]], int] | None = None

    def __post_init__(self) -> None:
        if set(self.checks) != set(self.defaults):
            raise ValueError(f"family {self.name!r}: checks and defaults name different keys")
        if self.mode not in ("plan", "control"):
            raise ValueError(f"family {self.name!r}: mode must be 'plan' or 'control'")
        if (self.draw is None) == (self.pick is None):
            raise ValueError(f"family {self.name!r}: give draw (random) or pick (fixed)")
        if (self.pick is None) != (self.size is None):
            raise ValueError(f"family {self.name!r}: a fixed family needs pick and size")

    @property
    def fixed(self) -> bool:
        """Whether the family names its scenes (``pick``) rather than drawing them."""
        return self.pick is not None

    def check(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """``[family_params]`` validated and filled with defaults.

        Raises:
            UnknownNameError: On an unknown key (``family_params.<key>``, lists the valid ones).
            InputError: On a bad value, naming ``family_params.<key>``.
        """
        if not isinstance(params, Mapping):
            raise InputError("family_params", f"must be a table, got {schema.describe(params)}")
        for key in params:
            if key not in self.defaults:
                raise UnknownNameError(f"family_params.{key}", str(key), self.defaults)
        out = {}
        for key, default in self.defaults.items():
            out[key] = self.checks[key](params.get(key, default), f"family_params.{key}")
        if self.relate is not None:
            self.relate(out)
        return out


# --- checkers ---------------------------------------------------------------------------


def count_range(minimum: int) -> Checker:
    """Checker of an integer count or ``[lo, hi]`` of them, ``minimum <= lo <= hi``."""

    def check(value: Any, key: str) -> list[int]:
        lo, hi = _pair(value, key)
        lo = schema.integer(lo, f"{key}[0]" if _is_pair(value) else key, ge=minimum)
        hi = schema.integer(hi, f"{key}[1]" if _is_pair(value) else key, ge=minimum)
        return _ordered(lo, hi, key)

    return check


def real_range(unit: str, *, gt: float | None = None, ge: float | None = None) -> Checker:
    """Checker of a finite number or ``[lo, hi]`` of them, bounded below by ``gt``/``ge``."""

    def check(value: Any, key: str) -> list[float]:
        lo, hi = _pair(value, key)
        lo = schema.number(lo, f"{key}[0]" if _is_pair(value) else key, unit, gt=gt, ge=ge)
        hi = schema.number(hi, f"{key}[1]" if _is_pair(value) else key, unit, gt=gt, ge=ge)
        return _ordered(lo, hi, key)

    return check


def real(
    unit: str, *, gt: float | None = None, ge: float | None = None, le: float | None = None
) -> Checker:
    """Checker of one finite number in ``(gt or ge, le]``."""

    def check(value: Any, key: str) -> float:
        v = schema.number(value, key, unit, gt=gt, ge=ge)
        if le is not None and v > le:
            raise InputError(key, f"must be <= {le:g}{f' [{unit}]' if unit else ''}, got {v:g}")
        return v

    return check


def one_of(choices: Sequence[str]) -> Checker:
    """Checker of one name among ``choices``."""

    def check(value: Any, key: str) -> str:
        return schema.choice(value, key, choices)

    return check


def names(choices: Sequence[str]) -> Checker:
    """Checker of a non-empty array of names among ``choices`` (one name: an array of it)."""

    def check(value: Any, key: str) -> list[str]:
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, (list, tuple)) or not items:
            raise InputError(
                key, f"must be a non-empty array of {', '.join(choices)}; "
                f"got {schema.describe(value)}"
            )
        return [schema.choice(v, f"{key}[{i}]", choices) for i, v in enumerate(items)]

    return check


def integers(minimum: int) -> Checker:
    """Checker of an array of integers ``>= minimum`` (empty: not given)."""

    def check(value: Any, key: str) -> list[int]:
        if not isinstance(value, (list, tuple)):
            raise InputError(key, f"must be an array of integers, got {schema.describe(value)}")
        return [schema.integer(v, f"{key}[{i}]", ge=minimum) for i, v in enumerate(value)]

    return check


def check_band(p: Mapping[str, Any], inner: str, outer: str) -> None:
    """Raise InputError on ``family_params.<outer>`` unless ``p[outer] > p[inner]``."""
    if not p[outer] > p[inner]:
        raise InputError(
            f"family_params.{outer}",
            f"must be greater than {inner} = {p[inner]:g} [m], got {p[outer]:g}",
        )


def _is_pair(value: Any) -> bool:
    return isinstance(value, (list, tuple))


def _pair(value: Any, key: str) -> tuple[Any, Any]:
    if _is_pair(value):
        if len(value) != 2:
            raise InputError(key, f"must be one value or [lo, hi], got {len(value)} values")
        return value[0], value[1]
    return value, value


def _ordered(lo: Any, hi: Any, key: str) -> list[Any]:
    if lo > hi:
        raise InputError(key, f"must be [lo, hi] with lo <= hi, got [{lo:g}, {hi:g}]")
    return [lo, hi]


# --- sampling ---------------------------------------------------------------------------


def uniform(rng: np.random.Generator, bounds: Sequence[float]) -> float:
    """A float uniform in ``[lo, hi]`` (``lo`` when they are equal)."""
    lo, hi = bounds
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def integer(rng: np.random.Generator, bounds: Sequence[int]) -> int:
    """An int uniform in ``lo..hi``, both included."""
    lo, hi = bounds
    return int(rng.integers(lo, hi + 1))


def log_integer(rng: np.random.Generator, bounds: Sequence[int]) -> int:
    """An int in ``lo..hi`` (``lo >= 1``) with a log-uniform law.

    It is ``floor(x)`` with ``log x`` uniform in ``[log lo, log(hi + 1))``, so ``P(n)``
    is proportional to ``log((n + 1) / n)``.
    """
    lo, hi = bounds
    if lo == hi:
        return int(lo)
    x = math.exp(rng.uniform(math.log(lo), math.log(hi + 1)))
    return int(min(hi, max(lo, math.floor(x))))


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from a point to segments.

    Args:
        p: (d,) point [m].
        a: (n, d) segment starts [m].
        b: (n, d) segment ends [m].

    Returns:
        (n,) distance of ``p`` to each segment [m].
    """
    from newtonapf.geometry.segments import closest_on_segments_to_points

    _, closest = closest_on_segments_to_points(a, b, np.asarray(p, dtype=float)[None])
    return np.linalg.norm(closest[:, 0] - p, axis=1)


def plain(x: Any) -> Any:
    """``x`` with every numpy scalar or array turned into Python floats, ints and lists."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [plain(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    return x
