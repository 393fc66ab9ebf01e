"""Suite files: a seeded family of scenes, the variants to compare, and a grid to sweep.

A suite is a TOML file (``suites/*.toml``)::

    name = "planar_random"
    family = "planar_random"      # a generator of newtonapf.bench.families
    seed = 20261215
    count = 1000                  # scenes
    timeout = 60.0                # [s] per run

    [family_params]               # the generator's parameters
    links = [10, 20]

    [[variants]]                  # each a table of scene overrides by dotted key
    label = "newton"              # optional display name
    "solver.method" = "newton"

    [grid]                        # dotted keys -> lists, swept as a Cartesian product
    "field.rho1" = [0.1, 0.13, 0.2]

A run is identified by ``(scene, variant, grid)`` indices; :meth:`Suite.runs` lists them
in that order. Every key is checked here, with one line naming it; the overrides are
checked again by the scene loader on the first scene (:func:`check_overrides`).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from newtonapf.bench.families import Family, get_family
from newtonapf.bench.overrides import ALPHA_SCALE, RUN_KEYS, check_key
from newtonapf.errors import InputError
from newtonapf.scene import schema
from newtonapf.scene.load import read_toml

SUITE_KEYS = ("name", "family", "seed", "count", "timeout", "family_params", "variants", "grid")
DEFAULT_TIMEOUT = 60.0
"""Per-run time limit when a suite gives none [s]."""


class SuiteError(InputError):
    """A suite file is invalid: the message names the key."""


@dataclass(frozen=True)
class Variant:
    """One method or setting to compare.

    Attributes:
        label: Display name: the ``label`` key, else the overrides as ``key=value``
            pairs, else ``"default"``.
        overrides: Dotted key -> value.
    """

    label: str
    overrides: dict[str, Any]


@dataclass(frozen=True)
class RunId:
    """A run's place in a suite: scene, variant and grid-point indices (from 0)."""

    scene: int
    variant: int
    grid: int

    def __str__(self) -> str:
        return f"s{self.scene:06d}-v{self.variant}-g{self.grid}"


@dataclass(frozen=True)
class Suite:
    """A validated suite file.

    Attributes:
        name: The suite's name (``--out`` defaults to ``bench-out/<name>``).
        family: The scene generator.
        seed: Base seed; scene i is drawn from ``SeedSequence([seed, i, attempt])``.
        count: Number of scenes.
        timeout: Per-run time limit [s].
        params: The generator's parameters, defaults filled.
        variants: The variants, at least one.
        grid: Dotted key -> values, in file order; empty for no sweep.
        source: Where it was read from.
    """

    name: str
    family: Family
    seed: int
    count: int
    timeout: float
    params: dict[str, Any]
    variants: tuple[Variant, ...]
    grid: dict[str, list[Any]] = field(default_factory=dict)
    source: str = "<dict>"

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """The swept keys, in file order."""
        return tuple(self.grid)

    def grid_points(self) -> list[dict[str, Any]]:
        """Every point of the grid (a Cartesian product, last key fastest); ``[{}]`` without."""
        return self._points

    @functools.cached_property
    def _points(self) -> list[dict[str, Any]]:
        keys = self.grid_keys
        return [dict(zip(keys, values, strict=True))
                for values in itertools.product(*(self.grid[k] for k in keys))]

    def overrides(self, run: RunId) -> dict[str, Any]:
        """The run's overrides: its variant's, then its grid point's."""
        return {**self.variants[run.variant].overrides, **self.grid_points()[run.grid]}

    def runs(self, limit: int | None = None) -> Iterator[RunId]:
        """Every run of the first ``limit`` scenes (all when None), scene-major."""
        n = self.count if limit is None else min(limit, self.count)
        points = len(self.grid_points())
        for s in range(n):
            for v in range(len(self.variants)):
                for g in range(points):
                    yield RunId(s, v, g)

    def fingerprint(self) -> str:
        """A hash of everything that decides a run's result (not ``count`` or ``name``).

        Two suites with the same fingerprint give the same row for the same run id, so a
        resumed sweep may keep the rows of an earlier one.
        """
        doc = {
            "family": self.family.name, "seed": self.seed, "timeout": self.timeout,
            "params": self.params, "grid": self.grid,
            "variants": [v.overrides for v in self.variants],
        }
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _label(overrides: Mapping[str, Any]) -> str:
    if not overrides:
        return "default"
    return ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in overrides.items())


def _variants(value: Any) -> tuple[Variant, ...]:
    if value is None:
        return (Variant("default", {}),)
    if not isinstance(value, list) or not value:
        raise SuiteError("variants", "must be a non-empty array of tables ([[variants]])")
    out, labels = [], set()
    for i, t in enumerate(value):
        where = f"variants[{i}]"
        if not isinstance(t, Mapping):
            raise SuiteError(where, f"must be a table, got {schema.describe(t)}")
        t = dict(t)
        label = t.pop("label", None)
        if label is not None and not isinstance(label, str):
            raise SuiteError(f"{where}.label", f"must be a string, got {schema.describe(label)}")
        for k, v in t.items():
            _check_override(k, v, f'{where}."{k}"')
        label = label or _label(t)
        if label in labels:
            raise SuiteError(f"{where}.label", f"{label!r} names two variants; give each a label")
        labels.add(label)
        out.append(Variant(label, t))
    return tuple(out)


def _check_override(key: str, value: Any, where: str) -> None:
    try:
        check_key(key, where)
    except InputError as e:
        raise SuiteError(e.field, e.reason) from None
    if key in RUN_KEYS and value not in RUN_KEYS[key]:
        choices = ", ".join(RUN_KEYS[key])
        raise SuiteError(where, f"must be one of {choices}, got {schema.describe(value)}")
    if key == ALPHA_SCALE:
        try:
            schema.number(value, where, "", gt=0.0)
        except InputError as e:
            raise SuiteError(e.field, e.reason) from None


def _grid(value: Any, variants: tuple[Variant, ...]) -> dict[str, list[Any]]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise SuiteError("grid", f"must be a table, got {schema.describe(value)}")
    grid = {}
    for k, values in value.items():
        where = f'grid."{k}"'
        if not isinstance(values, list) or not values:
            raise SuiteError(where, "must be a non-empty array of values to sweep")
        for j, v in enumerate(values):
            _check_override(k, v, f"{where}[{j}]")
        for i, var in enumerate(variants):
            if k in var.overrides:
                raise SuiteError(where, f"is also set by variants[{i}]; sweep it or set it")
        grid[str(k)] = list(values)
    return grid


def suite_from_dict(d: Any, source: str = "<dict>") -> Suite:
    """Validate a suite table.

    Raises:
        SuiteError: On a missing, unknown or invalid key (one line naming it).
        UnknownNameError: On an unknown family (lists the valid ones).
    """
    try:
        t = schema.table(d, "", SUITE_KEYS, required=("name", "family", "seed", "count"),
                         what={"name": "a string", "family": "a generator's name",
                               "seed": "an integer", "count": "an integer >= 1"})
        name = t["name"]
        if not isinstance(name, str) or not name.strip() or os.sep in name:
            raise SuiteError("name", f"must be a non-empty string without {os.sep!r}, got "
                                     f"{schema.describe(name)}")
        if not isinstance(t["family"], str):
            raise SuiteError("family", f"must be a string, got {schema.describe(t['family'])}")
        family = get_family(t["family"], "family")
        seed = schema.integer(t["seed"], "seed", ge=0)
        count = schema.integer(t["count"], "count", ge=1)
        timeout = schema.number(t.get("timeout", DEFAULT_TIMEOUT), "timeout", "s", gt=0.0)
        params = family.check(t.get("family_params", {}))
        if family.size is not None and count != family.size(params):
            raise SuiteError("count", f"must be {family.size(params)}, the number of scenes "
                                      f"family {family.name!r} names, got {count}")
        variants = _variants(t.get("variants"))
        grid = _grid(t.get("grid"), variants)
    except SuiteError:
        raise
    except InputError as e:
        raise SuiteError(e.field, e.reason) from None
    return Suite(name, family, seed, count, timeout, params, variants, grid, source)


def load_suite(path: str | os.PathLike[str]) -> Suite:
    """Read and validate a suite file; errors are one line naming the file and the key."""
    path = Path(path)
    try:
        d = read_toml(path)
    except InputError as e:
        raise SuiteError(e.field, e.reason.replace("scene file", "suite file")) from None
    try:
        return suite_from_dict(d, str(path))
    except InputError as e:
        raise SuiteError(f"{path}: {e.field}", e.reason) from None
