"""Plots of a finished sweep, written as PNG next to its ``summary.md``.

Each plot has a data function that the tests check and a drawing function that writes
one file and returns its path, or None (``[]`` for the heat maps) when the rows cannot
make that plot:

- :func:`success_vs` / :func:`success_data`: success rate with Wilson error bars against
  a scene descriptor, one line per variant (``success_vs_<key>.png``);
- :func:`iterations_cdf` / :func:`cdf_points`: the empirical CDF of the iterations of the
  successful runs over all runs, so that each curve ends at its success rate
  (``iterations_cdf.png``);
- :func:`clearance_histograms` / :func:`clearance_values`: min clearance per variant, one
  panel each, with ``rho0`` at 0 (``clearance_hist.png``);
- :func:`sensitivity_heatmap` / :func:`heatmap_grid`: success rate over a 2-D grid, one map
  per variant (``sensitivity_<variant>.png``).

Variants are told apart by their index and shown by their label
(:func:`~newtonapf.bench.report.variant_names`); lines pool every grid point of a variant.
Figures are :class:`matplotlib.figure.Figure` objects rendered by Agg: nothing here
touches pyplot's global state, selects a backend or opens a window, and a figure is
released when its function returns.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullLocator

from newtonapf.bench.report import Row, is_success, variant_names, variant_of
from newtonapf.bench.stats import is_missing, present, wilson_interval
from newtonapf.errors import InputError
from newtonapf.figstyle import DPI, figure, styled

SCENE_KEYS = ("scene.n_links", "scene.max_speed", "scene.n_obstacles")
"""Scene descriptors that :func:`write_plots` draws success against, when present."""


_VIOLATION_COLOR = "firebrick"



def _out(out_dir: str | Path) -> Path:
    """The output directory, created if needed."""
    path = Path(out_dir)
    if path.exists() and not path.is_dir():
        raise InputError("out", f"{path} exists and is not a directory")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _save(fig: Figure, path: Path) -> Path:
    """Render ``fig`` to the PNG ``path`` with Agg, release it and return the path."""
    fig.savefig(path, dpi=DPI, facecolor="white")
    fig.clear()
    return path


def _colors(n: int) -> np.ndarray:
    """(n, 4) distinct RGBA colours: tab10 up to 10 lines, a turbo ramp above."""
    if n <= 10:
        return mpl.colormaps["tab10"](np.arange(n))
    return mpl.colormaps["turbo"](np.linspace(0.05, 0.95, n))


def _by_variant(rows: Sequence[Row]) -> dict[str, list[Row]]:
    """Variant display name -> its rows, in variant order."""
    names = variant_names(rows)
    out: dict[str, list[Row]] = {name: [] for name in names.values()}
    for row in rows:
        out[names[variant_of(row)]].append(row)
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _usable(value: Any) -> bool:
    """Whether a descriptor's cell can be placed on an axis: present, and finite if a number."""
    if is_missing(value):
        return False
    return not _is_number(value) or math.isfinite(float(value))


def _wide(values: np.ndarray) -> bool:
    """Whether positive ``values`` spread over more than a factor of 10 (a log axis)."""
    return values.size > 0 and float(values.min()) > 0 and values.max() > 10 * values.min()


def _short(key: str) -> str:
    """A column name without its ``scene.`` prefix."""
    return key.removeprefix("scene.")


# ---------------------------------------------------------------- success vs a descriptor


@dataclass(frozen=True)
class SuccessCurve:
    """Success rate of one variant per value (or bin) of a scene descriptor.

    Attributes:
        x: (B,) positions: the value, the bin's midpoint (geometric on a log axis), or
            the category's index.
        runs: (B,) runs per point.
        successes: (B,) successful runs per point.
        rate: (B,) ``successes / runs`` (fraction).
        low: (B,) lower end of the 95 % Wilson interval (fraction).
        high: (B,) upper end (fraction).
    """

    x: np.ndarray
    runs: np.ndarray
    successes: np.ndarray
    rate: np.ndarray
    low: np.ndarray
    high: np.ndarray


@dataclass(frozen=True)
class SuccessData:
    """What :func:`success_vs` draws.

    Attributes:
        key: The descriptor's column, e.g. ``"scene.n_links"``.
        curves: Variant name -> its curve, in variant order (variants without a value of
            ``key`` are left out).
        log: Whether x is on a log axis (positive values spread over more than 10x).
        edges: (bins + 1,) bin edges when the values were binned, else None.
        categories: Category names when ``key`` is not numeric (x is their index), else
            None.
    """

    key: str
    curves: dict[str, SuccessCurve]
    log: bool
    edges: np.ndarray | None
    categories: list[str] | None


def success_data(
    rows: Iterable[Row], key: str, *, bins: int = 5, max_points: int = 8
) -> SuccessData | None:
    """Success rate per variant against the scene descriptor ``key``.

    A numeric descriptor with at most ``max_points`` distinct values gets a point per
    value; with more it is cut into ``bins`` equal bins, log-spaced when it spreads over
    more than 10x (the number of links), linear otherwise (obstacle speeds). A
    non-numeric one (a robot's name, a ``hard`` flag) gets a point per category.

    Args:
        rows: The sweep's rows.
        key: A column, e.g. ``"scene.max_speed"``.
        bins: Number of bins for a descriptor with many values, ``>= 1``.
        max_points: Most distinct values drawn one point each, ``>= 2``.

    Returns:
        The curves, or None when no row has the column or it has fewer than 2 distinct
        values.

    Raises:
        InputError: If ``bins`` or ``max_points`` is out of range.
    """
    if bins < 1:
        raise InputError("plots.bins", f"must be >= 1, got {bins}")
    if max_points < 2:
        raise InputError("plots.max_points", f"must be >= 2, got {max_points}")
    rows = [row for row in rows if _usable(row.get(key))]
    if not rows:
        return None
    values = [row[key] for row in rows]
    edges: np.ndarray | None = None
    categories: list[str] | None = None
    log = False
    if all(_is_number(v) for v in values):
        numbers = np.array(values, dtype=float)
        distinct = np.unique(numbers)
        if distinct.size < 2:
            return None
        log = _wide(distinct)
        if distinct.size <= max_points:
            positions, point = distinct, np.searchsorted(distinct, numbers)
        else:
            lo, hi = float(distinct[0]), float(distinct[-1])
            edges = np.geomspace(lo, hi, bins + 1) if log else np.linspace(lo, hi, bins + 1)
            point = np.clip(np.searchsorted(edges, numbers, side="right") - 1, 0, bins - 1)
            mids = np.sqrt(edges[:-1] * edges[1:]) if log else 0.5 * (edges[:-1] + edges[1:])
            positions = mids
    else:
        texts = [str(v) for v in values]
        categories = sorted(set(texts))
        if len(categories) < 2:
            return None
        index = {c: i for i, c in enumerate(categories)}
        positions = np.arange(len(categories), dtype=float)
        point = np.array([index[c] for c in texts])
    names = variant_names(rows)
    row_names = np.array([names[variant_of(r)] for r in rows], dtype=object)
    won = np.array([is_success(r) for r in rows], dtype=bool)
    curves = {}
    for name in names.values():
        mask = row_names == name
        if not mask.any():
            continue
        runs = np.bincount(point[mask], minlength=positions.size)
        succ = np.bincount(point[mask & won], minlength=positions.size)
        keep = runs > 0
        interval = [wilson_interval(int(s), int(n)) for s, n in zip(succ[keep], runs[keep],
                                                                       strict=True)]
        curves[name] = SuccessCurve(
            x=positions[keep].astype(float),
            runs=runs[keep],
            successes=succ[keep],
            rate=succ[keep] / runs[keep],
            low=np.array([lo for lo, _ in interval]),
            high=np.array([hi for _, hi in interval]),
        )
    return SuccessData(key, curves, log, edges, categories)


def _dodge(x: np.ndarray, i: int, k: int, data: SuccessData) -> np.ndarray:
    """``x`` shifted a little for line ``i`` of ``k`` so that error bars do not overlap."""
    shift = i - (k - 1) / 2
    if data.categories is not None:
        return x + 0.06 * shift
    if data.log:
        decades = math.log10(float(np.max(x)) / float(np.min(x))) if x.size > 1 else 1.0
        return x * 10 ** (0.012 * max(decades, 0.5) * shift)
    span = float(np.ptp(x)) if x.size > 1 else 1.0
    return x + 0.012 * span * shift


@styled
def success_vs(rows: Iterable[Row], key: str, out_dir: str | Path, *, title: str) -> Path | None:
    """Success rate with Wilson error bars against a scene descriptor, a line per variant.

    Args:
        rows: The sweep's rows.
        key: A scene descriptor column, e.g. ``"scene.n_links"``; see :func:`success_data`
            for how its values become points.
        out_dir: Directory of the PNG (created if needed).
        title: The sweep's name, at the head of the title.

    Returns:
        ``out_dir / "success_vs_<key without scene.>.png"``, or None when the column is
        missing or has fewer than 2 distinct values.
    """
    data = success_data(rows, key)
    if data is None:
        return None
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", _short(key))
    path = _out(out_dir) / f"success_vs_{name}.png"
    fig = figure(6.4, 4.0)
    ax = fig.add_subplot()
    colors = _colors(len(data.curves))
    for i, (label, c) in enumerate(data.curves.items()):
        x = _dodge(c.x, i, len(data.curves), data)
        yerr = 100 * np.vstack([c.rate - c.low, c.high - c.rate])
        ax.errorbar(x, 100 * c.rate, yerr=yerr, marker="o", ms=4, capsize=3, color=colors[i],
                    label=f"{label} ({int(c.runs.sum())} runs)")
    if data.categories is not None:
        ax.set_xticks(np.arange(len(data.categories)), data.categories)
    if data.log:
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    binned = ""
    if data.edges is not None:  # ticks at the bin edges, so that a point reads as its bin
        ax.set_xticks(data.edges, [f"{e:.3g}" for e in data.edges])
        ax.xaxis.set_minor_locator(NullLocator())
        binned = f", {len(data.edges) - 1} bins (ticks at their edges)"
    ax.set_xlabel(f"{_short(key)}{binned}")
    ax.set_ylabel("Success rate [%] (95 % Wilson interval)")
    ax.set_ylim(-3, 103)
    ax.legend(loc="best")
    ax.set_title(f"{title}\nsuccess rate vs {_short(key)}")
    return _save(fig, path)


# ---------------------------------------------------------------- iterations CDF


def cdf_points(rows: Iterable[Row]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per variant, the iterations of its successful runs against the fraction of its runs.

    ``x`` (K,) is the sorted iteration counts of the successful runs that report one, and
    ``y`` (K,) is ``1..K`` over the variant's number of runs, so that ``y[-1]`` is the
    success rate: a curve that ends lower failed more. A variant with no success has
    empty arrays.

    Args:
        rows: The sweep's rows (control runs: ``iterations`` is ticks to the goal).

    Returns:
        Variant name -> ``(x, y)``, in variant order.
    """
    out = {}
    for name, members in _by_variant(list(rows)).items():
        x = np.sort(present(row.get("iterations") for row in members if is_success(row)))
        y = np.arange(1, x.size + 1) / max(len(members), 1)
        out[name] = (x, y)
    return out


@styled
def iterations_cdf(rows: Iterable[Row], out_dir: str | Path, *, title: str) -> Path | None:
    """Empirical CDF of the iterations of successful runs, one step curve per variant.

    Args:
        rows: The sweep's rows.
        out_dir: Directory of the PNG (created if needed).
        title: The sweep's name, at the head of the title.

    Returns:
        ``out_dir / "iterations_cdf.png"``, or None when no run succeeded with an
        iteration count.
    """
    points = cdf_points(rows)
    if not any(x.size for x, _ in points.values()):
        return None
    path = _out(out_dir) / "iterations_cdf.png"
    every = np.concatenate([x for x, _ in points.values()])
    right = float(every.max())
    fig = figure(6.4, 4.0)
    ax = fig.add_subplot()
    colors = _colors(len(points))
    for i, (label, (x, y)) in enumerate(points.items()):
        rate = float(y[-1]) if y.size else 0.0
        text = f"{label} ({100 * rate:.1f} % at goal)"
        if x.size == 0:
            ax.plot([], [], color=colors[i], label=text)
            continue
        # Start at 0 and run flat to the common right edge, where the height is the rate.
        xs = np.concatenate([[x[0]], x, [right]])
        ys = np.concatenate([[0.0], y, [y[-1]]])
        ax.step(xs, 100 * ys, where="post", color=colors[i], label=text)
    if _wide(every):
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_xlabel("Iterations to the goal (control: ticks)")
    ax.set_ylabel("Runs at the goal within x iterations [%]")
    ax.set_ylim(-2, 102)
    ax.legend(loc="lower right")
    ax.set_title(f"{title}\niterations of successful runs; each curve ends at its success rate")
    return _save(fig, path)


# ---------------------------------------------------------------- clearance histograms


def clearance_values(rows: Iterable[Row]) -> dict[str, np.ndarray]:
    """Per variant, the finite min clearances ``rho - rho0`` [m] of the runs that report one.

    Returns:
        Variant name -> (K,) min clearances [m], in variant order (empty when none).
    """
    out = {}
    for name, members in _by_variant(list(rows)).items():
        values = present(row.get("min_clearance") for row in members)
        out[name] = values[np.isfinite(values)]
    return out


def _clearance_edges(lo: float, hi: float, n_bins: int) -> np.ndarray:
    """Bin edges [mm] over ``[lo, hi]`` with 0 on an edge, so no bin mixes in and out of rho0."""
    if hi <= lo:  # every run at the same clearance
        return np.array([lo, lo + 1.0]) if lo >= 0 else np.array([lo, 0.0])
    width = (hi - lo) / n_bins
    return width * np.arange(math.floor(lo / width), math.ceil(hi / width) + 1)


@styled
def clearance_histograms(
    rows: Iterable[Row], out_dir: str | Path, *, title: str
) -> Path | None:
    """Histograms of the runs' min clearance, one panel per variant on a shared x axis.

    A dashed line at 0 marks ``rho0``; left of it (shaded) is inside the forbidden zone.

    Args:
        rows: The sweep's rows.
        out_dir: Directory of the PNG (created if needed).
        title: The sweep's name, at the head of the title.

    Returns:
        ``out_dir / "clearance_hist.png"``, or None when no run reports a clearance.
    """
    values = clearance_values(rows)
    every = np.concatenate(list(values.values())) if values else np.zeros(0)
    if every.size == 0:
        return None
    path = _out(out_dir) / "clearance_hist.png"
    mm = {name: 1e3 * v for name, v in values.items()}
    lo, hi = min(0.0, float(every.min()) * 1e3), float(every.max()) * 1e3
    edges = _clearance_edges(lo, hi, int(np.clip(np.sqrt(every.size), 10, 40)))
    fig = figure(6.4, 0.6 + 1.5 * len(mm))
    axes = fig.subplots(len(mm), 1, sharex=True, squeeze=False)[:, 0]
    colors = _colors(len(mm))
    for ax, color, (label, v) in zip(axes, colors, mm.items(), strict=True):
        if v.size:
            ax.hist(v, bins=edges, color=color, alpha=0.85)
            below = int(np.sum(v < 0))
            text = (f"{label}: {v.size} runs, min {v.min():.1f} mm, "
                    f"{below} below rho0")
        else:
            text = f"{label}: no run reports a clearance"
        ax.axvline(0.0, color=_VIOLATION_COLOR, ls="--", lw=1.0)
        ax.set_title(text, loc="left")
        ax.set_ylabel("Runs")
    left = min(float(edges[0]), -0.02 * (float(edges[-1]) - float(edges[0])))
    for ax in axes:
        ax.axvspan(left, 0.0, color=_VIOLATION_COLOR, alpha=0.08, lw=0)
        ax.set_xlim(left, float(edges[-1]))
    axes[-1].set_xlabel("Min clearance rho - rho0 [mm] (dashed: rho0)")
    fig.suptitle(f"{title}\nmin clearance per run")
    return _save(fig, path)


# ---------------------------------------------------------------- sensitivity heat map


@dataclass(frozen=True)
class HeatGrid:
    """Success rate of one variant over a 2-D grid.

    Attributes:
        keys: The two grid keys; the first indexes rows, the second columns.
        values0: (n0,) sorted values of the first key (over every variant's rows).
        values1: (n1,) sorted values of the second key.
        runs: (n0, n1) runs per cell.
        successes: (n0, n1) successful runs per cell.
        rate: (n0, n1) success rate per cell (fraction); NaN where a cell has no run.
    """

    keys: tuple[str, str]
    values0: list[Any]
    values1: list[Any]
    runs: np.ndarray
    successes: np.ndarray
    rate: np.ndarray


def _hashable(value: Any) -> Any:
    return tuple(value) if isinstance(value, (list, np.ndarray)) else value


def _order(value: Any) -> tuple[int, Any]:
    """Sort key: numbers by value, anything else by its text after them."""
    return (0, float(value)) if _is_number(value) else (1, str(value))


def heatmap_grid(rows: Iterable[Row], grid_keys: Sequence[str], variant: int) -> HeatGrid | None:
    """The per-cell success rates of variant ``variant`` over a 2-D grid.

    Args:
        rows: The sweep's rows.
        grid_keys: Exactly two grid keys (dotted, without ``grid.``).
        variant: Variant index.

    Returns:
        The grid, or None when there are not two keys, a ``grid.<key>`` column is
        missing, or the variant has no row.
    """
    if len(grid_keys) != 2:
        return None
    rows = list(rows)
    columns = [f"grid.{k}" for k in grid_keys]
    rows = [r for r in rows if all(not is_missing(_hashable(r.get(c))) for c in columns)]
    if not rows:
        return None
    axes = [sorted({_hashable(r[c]) for r in rows}, key=_order) for c in columns]
    index = [{v: i for i, v in enumerate(a)} for a in axes]
    runs = np.zeros((len(axes[0]), len(axes[1])), dtype=int)
    successes = np.zeros_like(runs)
    mine = [r for r in rows if variant_of(r) == variant]
    if not mine:
        return None
    for r in mine:
        i, j = (index[k][_hashable(r[c])] for k, c in enumerate(columns))
        runs[i, j] += 1
        successes[i, j] += is_success(r)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(runs > 0, successes / np.maximum(runs, 1), np.nan)
    return HeatGrid((grid_keys[0], grid_keys[1]), axes[0], axes[1], runs, successes, rate)


def _tick(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


@styled
def sensitivity_heatmap(
    rows: Iterable[Row], grid_keys: Sequence[str], out_dir: str | Path, *, title: str
) -> list[Path]:
    """One heat map of success rate over a 2-D grid per variant, cells annotated.

    Args:
        rows: The sweep's rows.
        grid_keys: The suite's grid keys; only a grid of exactly two keys is drawn.
        out_dir: Directory of the PNGs (created if needed).
        title: The sweep's name, at the head of each title.

    Returns:
        ``out_dir / "sensitivity_<variant index>.png"`` per variant, in variant order;
        ``[]`` unless there are two grid keys with their columns and more than one cell.
    """
    rows = list(rows)
    if len(grid_keys) != 2:
        return []
    names = variant_names(rows)
    paths = []
    for variant, label in names.items():
        grid = heatmap_grid(rows, grid_keys, variant)
        if grid is None or grid.runs.size < 2:
            continue
        n0, n1 = grid.runs.shape
        fig = figure(max(3.6, 1.6 + 0.8 * n1), max(2.8, 1.4 + 0.5 * n0))
        ax = fig.add_subplot()
        image = ax.imshow(np.ma.masked_invalid(100 * grid.rate), origin="lower", aspect="auto",
                          cmap="viridis", vmin=0.0, vmax=100.0, interpolation="nearest")
        for i in range(n0):
            for j in range(n1):
                if grid.runs[i, j] == 0:
                    ax.text(j, i, "no runs", ha="center", va="center", fontsize=7, color="0.4")
                    continue
                rate = grid.rate[i, j]
                ax.text(j, i, f"{100 * rate:.0f} %\nn={grid.runs[i, j]}", ha="center",
                        va="center", fontsize=7, color="black" if rate > 0.6 else "white")
        ax.set_xticks(np.arange(n1), [_tick(v) for v in grid.values1])
        ax.set_yticks(np.arange(n0), [_tick(v) for v in grid.values0])
        ax.set_xlabel(grid.keys[1])
        ax.set_ylabel(grid.keys[0])
        ax.grid(False)
        fig.colorbar(image, ax=ax, label="Success rate [%]")
        ax.set_title(f"{title}\n{label}: success rate")
        paths.append(_save(fig, _out(out_dir) / f"sensitivity_{variant}.png"))
    return paths


# ---------------------------------------------------------------- all of them


def write_plots(
    rows: Iterable[Row], grid_keys: Sequence[str], out_dir: str | Path, *, title: str
) -> list[Path]:
    """Every plot the rows can make, in a fixed order.

    Success against each of :data:`SCENE_KEYS` that the rows carry, the iterations CDF,
    the clearance histograms and, for a 2-D grid, the heat maps.

    Args:
        rows: The sweep's rows.
        grid_keys: The suite's grid keys (dotted, without ``grid.``); empty without a grid.
        out_dir: Directory of the PNGs (created if needed).
        title: The sweep's name, at the head of every title.

    Returns:
        The paths written.
    """
    rows = list(rows)
    made: list[Path | None] = [success_vs(rows, key, out_dir, title=title) for key in SCENE_KEYS]
    made.append(iterations_cdf(rows, out_dir, title=title))
    made.append(clearance_histograms(rows, out_dir, title=title))
    paths = [p for p in made if p is not None]
    return paths + sensitivity_heatmap(rows, grid_keys, out_dir, title=title)
