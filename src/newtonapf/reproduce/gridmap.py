"""The grid points of the paper map: Tests 1 and 2 over k_rep, rho1 and alpha, and the criterion.

``suites/paper_table4.toml`` runs the reproduction's five paper-step rows (the scene
files ``scenes/paper/test2_{newton,gd,momentum}.toml`` and ``test1_{newton,gd}.toml``,
every other setting as written) at every point of a grid over ``field.k_rep``,
``field.rho1`` and ``bench.alpha_scale``, one factor on every row's alpha. The step rule
of the reproduction so holds at every point: in Test 2 gradient descent takes half of
Newton's alpha and momentum a quarter, in Test 1 both methods take Newton's alpha. This
module gathers that sweep's rows into one :class:`Point` per grid point and ranks them;
:mod:`newtonapf.reproduce.papermap` writes the map, :mod:`newtonapf.reproduce.mapplots`
its heat maps.

"Nearest the paper" is one criterion, :func:`score`: the sum over Test 2's three methods
of ``log(ours / paper)^2``, the squared log ratios of the iteration counts to Table 4's
55, 18073 and 7928. A point where any of the three stops short of the goal has no
score. The target (:func:`meets_target`) is all three within 25 % of the paper's and
Newton's Test 1 last-link clearance above gradient descent's.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from newtonapf.errors import InputError
from newtonapf.reproduce import config
from newtonapf.reproduce.tables import PAPER_TABLE4

SUITE = "paper_table4"
"""The suite's name: ``suites/paper_table4.toml``, published in ``docs/bench/paper_table4/``."""

GRID_KEYS = ("field.k_rep", "field.rho1", "bench.alpha_scale")
"""The swept keys, in the suite's order."""

ROWS: dict[str, tuple[str, str]] = {
    f"paper/{config.scene_file(t, m)}": (t, m) for t in config.TESTS for m in config.METHODS[t]
}
"""Scene file -> (test, method) of the five paper-step rows."""

TARGET = 0.25
"""The target's tolerance: each Test 2 count within this fraction of the paper's."""


@dataclass(frozen=True)
class Setting:
    """One grid point's values.

    Attributes:
        k_rep: Repulsion gain [J m].
        rho1: Influence distance [m].
        alpha_scale: Factor on every row's alpha (1: the reproduction's).
    """

    k_rep: float
    rho1: float
    alpha_scale: float

    def overrides(self) -> dict[str, float]:
        """The setting as the suite's dotted override keys (see :data:`GRID_KEYS`)."""
        return dict(zip(GRID_KEYS, (self.k_rep, self.rho1, self.alpha_scale), strict=True))


@dataclass(frozen=True)
class Point:
    """The five rows of one grid point.

    Attributes:
        grid: The grid index.
        setting: Its values.
        alpha: Test 2 method -> its alpha [rad] (Test 1's is Newton's).
        iterations: Test 2 method -> iterations to the goal tolerance, None when its run
            stopped short (see ``stops``).
        stops: Test 2 method -> the run's stop reason (``goal``, ``stagnation``, ...).
        clearance: Test 1 method -> minimum ``rho(15, j) - rho0`` of the last link [m].
        cuts: ``"test/method"`` -> safety cuts of that run (steps the continuous
            collision check shortened).
        overrides: Every override of the point's runs, the suite's variant's and the
            grid point's, by dotted key: what ``reproduce`` applies to run the point.
    """

    grid: int
    setting: Setting
    alpha: dict[str, float]
    iterations: dict[str, int | None]
    stops: dict[str, str]
    clearance: dict[str, float]
    cuts: dict[str, int]
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def score(self) -> float | None:
        """:func:`score` of the Test 2 counts."""
        return score(self.iterations)

    def ratio(self, method: str) -> float | None:
        """Test 2 iterations of ``method`` over Newton's, None when either is missing."""
        n, m = self.iterations.get("newton"), self.iterations.get(method)
        return None if n is None or m is None else m / n


def score(iterations: Mapping[str, int | None]) -> float | None:
    """The criterion: ``sum_m log(ours_m / paper_m)^2`` over Table 4's three methods.

    Args:
        iterations: Method -> iterations to the goal, None when not reached.

    Returns:
        The sum, 0 at the paper's counts; None when a method did not reach the goal.
    """
    total = 0.0
    for method, paper in PAPER_TABLE4.items():
        ours = iterations.get(method)
        if ours is None or ours <= 0:
            return None
        total += math.log(ours / paper) ** 2
    return total


def within(value: float | None, paper: float, tolerance: float = TARGET) -> bool:
    """Whether ``value`` is within ``tolerance`` (a fraction) of ``paper``."""
    return value is not None and abs(value / paper - 1.0) <= tolerance + 1e-12


def meets_target(point: Point) -> bool:
    """All three Test 2 counts within :data:`TARGET` of the paper's, Newton clearer in Test 1."""
    counts = all(within(point.iterations.get(m), p) for m, p in PAPER_TABLE4.items())
    return counts and point.clearance["newton"] > point.clearance["gd"]


# ---------------------------------------------------------------- reading the rows


def _cell(row: Mapping[str, Any], key: str) -> Any:
    if key not in row:
        raise InputError("rows", f"no column {key!r}: not the rows of {SUITE}")
    return row[key]


def points(rows: Iterable[Mapping[str, Any]]) -> list[Point]:
    """The sweep's rows gathered by grid point, in grid order.

    Raises:
        InputError: When the rows are not a sweep of the five rows of :data:`ROWS` over
            :data:`GRID_KEYS` (a column missing, a point without all five, a failed run).
    """
    by_grid: dict[int, dict[tuple[str, str], Mapping[str, Any]]] = {}
    for row in rows:
        file = _cell(row, "scene.file")
        if file not in ROWS:
            raise InputError("rows", f"scene {file!r} is not one of the map's {len(ROWS)} rows")
        if _cell(row, "status") != "ok":
            raise InputError("rows", f"{row.get('id')}: status {row.get('status')}, "
                                     f"{row.get('error')}")
        by_grid.setdefault(int(_cell(row, "grid")), {})[ROWS[file]] = row
    out = []
    for grid, runs in sorted(by_grid.items()):
        if len(runs) != len(ROWS):
            raise InputError("rows", f"grid point {grid} has {len(runs)} of the {len(ROWS)} rows")
        overrides = {json.dumps(json.loads(r["overrides"]), sort_keys=True) for r in runs.values()}
        if len(overrides) != 1:
            raise InputError("rows", f"grid point {grid}: its rows ran with other overrides")
        any_row = next(iter(runs.values()))
        setting = Setting(*(float(_cell(any_row, f"grid.{k}")) for k in GRID_KEYS))
        t2 = {m: runs[("test2", m)] for m in config.METHODS["test2"]}
        out.append(Point(
            grid=grid,
            setting=setting,
            alpha={m: float(r["parameters.alpha"]) for m, r in t2.items()},
            iterations={m: (int(r["goal_iteration"]) if r["goal_iteration"] >= 0 else None)
                        for m, r in t2.items()},
            stops={m: str(r["reason"]) for m, r in t2.items()},
            clearance={m: float(runs[("test1", m)]["min_clearance_last_link"])
                       for m in config.METHODS["test1"]},
            cuts={f"{t}/{m}": int(r["safety_cuts"]) for (t, m), r in sorted(runs.items())},
            overrides=json.loads(overrides.pop()),
        ))
    return out


def ranked(pts: Sequence[Point]) -> list[Point]:
    """The points with a score, nearest first (ties: lower grid index first)."""
    return sorted((p for p in pts if p.score is not None), key=lambda p: (p.score, p.grid))


def closest(pts: Sequence[Point]) -> Point:
    """The grid point the criterion puts nearest the paper.

    Raises:
        InputError: When no point has a score (no point where all three reach the goal).
    """
    order = ranked(pts)
    if not order:
        raise InputError("rows", "no grid point where all three Test 2 runs reach the goal")
    return order[0]


def axes(pts: Sequence[Point]) -> tuple[list[float], list[float], list[float]]:
    """The grid's sorted values of k_rep, rho1 and alpha_scale."""
    s = [p.setting for p in pts]
    return (sorted({x.k_rep for x in s}), sorted({x.rho1 for x in s}),
            sorted({x.alpha_scale for x in s}))


def neighbours(pts: Sequence[Point], centre: Point) -> list[Point]:
    """The grid points one step from ``centre`` along any of the three axes or diagonals.

    That is every point whose index on each axis differs from the centre's by at most
    one, the centre itself left out (up to 26).
    """
    ks, rs, ss = axes(pts)

    def where(p: Point) -> tuple[int, int, int]:
        return ks.index(p.setting.k_rep), rs.index(p.setting.rho1), ss.index(p.setting.alpha_scale)

    c = where(centre)
    return [p for p in pts if p is not centre
            and all(abs(i - j) <= 1 for i, j in zip(where(p), c, strict=True))]


def default_point(pts: Sequence[Point]) -> Point | None:
    """The point of the reproduction's own setting (alpha scale 1 at the row files' gains)."""
    from newtonapf.reproduce.runs import load_row

    f = load_row("test2", "newton").config["field"]
    for p in pts:
        s = p.setting
        if (math.isclose(s.k_rep, f["k_rep"], rel_tol=1e-9)
                and math.isclose(s.rho1, f["rho1"], rel_tol=1e-9) and s.alpha_scale == 1.0):
            return p
    return None


def read_points(folder: Path | str) -> list[Point]:
    """The grid points of the ``runs.parquet`` in ``folder`` (needs pyarrow)."""
    from newtonapf.bench.table import read_parquet

    return points(read_parquet(Path(folder) / "runs.parquet"))
