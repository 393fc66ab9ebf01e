"""The paper map: ``map.md`` and heat maps of a finished ``paper_table4`` sweep.

::

    newtonapf bench suites/paper_table4.toml --out docs/bench/paper_table4
    python -m newtonapf.reproduce.papermap docs/bench/paper_table4

The first runs the reproduction's five paper-step rows at every grid point
(:mod:`newtonapf.reproduce.gridmap` says how); the second reads its ``runs.parquet`` and
writes ``map.md`` (the grid, the criterion, the nearest points, the target, how the
counts spread around the nearest) and the heat maps (:mod:`newtonapf.reproduce.mapplots`)
beside it. ``tests/test_paper_map.py`` makes the map again from the rows and checks that
it is the same text.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from newtonapf.reproduce import config
from newtonapf.reproduce.gridmap import (
    GRID_KEYS,
    ROWS,
    SUITE,
    Point,
    axes,
    closest,
    default_point,
    meets_target,
    neighbours,
    ranked,
    read_points,
    within,
)
from newtonapf.reproduce.tables import PAPER_TABLE2, PAPER_TABLE4

NEAREST = 12
"""Grid points listed in the table of the nearest."""

MAP = "map.md"
"""The map's file name in the published folder."""

_NAMES = {"newton": "Newton", "gd": "gradient descent", "momentum": "momentum"}


# ---------------------------------------------------------------- markdown


def _count(value: int | None, stop: str | None = None) -> str:
    if value is None:
        return f"not reached ({stop})" if stop else "not reached"
    return str(value)


def _ratio(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.0f}"


def _mm(value: float) -> str:
    return f"{1e3 * value:.1f}"


def setting_text(point: Point) -> str:
    """``k_rep=0.005 J m, rho1=0.13 m, alpha=0.028 / 0.014 / 0.0071 rad``, one line."""
    s = point.setting
    alphas = " / ".join(f"{point.alpha[m]:.4g}" for m in config.METHODS["test2"])
    return (f"k_rep = {s.k_rep:g} J m, rho1 = {s.rho1:g} m, alpha = {alphas} rad "
            f"(Newton / gradient descent / momentum; alpha scale {s.alpha_scale:g})")


def _fixed(pts: Sequence[Point]) -> str:
    """The overrides that are not swept, ``key = value`` (the suite's variant)."""
    fixed = {k: v for k, v in pts[0].overrides.items() if k not in GRID_KEYS}
    if not fixed:
        return "nothing else"
    text = ", ".join(f"`{k} = {v}`" for k, v in sorted(fixed.items()))
    if "solver.stall_window" in fixed:
        text += (" (no stagnation stop: every run goes on to the goal or its iteration cap, "
                 "as Table 4 counts iterations to the goal)")
    return text


def _header() -> list[str]:
    return [
        "| # | k_rep [J m] | rho1 [m] | alpha, Newton [rad] | Newton | gradient descent "
        "| momentum | GD / Newton | momentum / Newton | score | Test 1 clearance, Newton "
        "[mm] | Test 1 clearance, GD [mm] | safety cuts | target |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]


def _line(rank: str, p: Point) -> str:
    s = p.setting
    sc = p.score
    cells = [
        rank, f"{s.k_rep:g}", f"{s.rho1:g}", f"{p.alpha['newton']:.4g}",
        *(_count(p.iterations[m], p.stops[m]) for m in config.METHODS["test2"]),
        _ratio(p.ratio("gd")), _ratio(p.ratio("momentum")),
        "n/a" if sc is None else f"{sc:.2f}",
        _mm(p.clearance["newton"]), _mm(p.clearance["gd"]), str(sum(p.cuts.values())),
        "met" if meets_target(p) else "missed",
    ]
    return "| " + " | ".join(cells) + " |"


def _paper_line() -> str:
    n = PAPER_TABLE4["newton"]
    cells = ["paper", "?", "?", "?", *(str(PAPER_TABLE4[m]) for m in config.METHODS["test2"]),
             f"{PAPER_TABLE4['gd'] / n:.0f}", f"{PAPER_TABLE4['momentum'] / n:.0f}", "0",
             _mm(PAPER_TABLE2["newton"]), _mm(PAPER_TABLE2["gd"]), "?", ""]
    return "| " + " | ".join(cells) + " |"


def _far(point: Point) -> str:
    """How far the point's counts are from the paper's, as factors."""
    parts = []
    for m, paper in PAPER_TABLE4.items():
        ours = point.iterations[m]
        ok = "within 25 %" if within(ours, paper) else "outside 25 %"
        parts.append(f"{_NAMES[m]} {ours} against {paper} (x{ours / paper:.2f}, {ok})")
    return "; ".join(parts)


def _spread(pts: Sequence[Point], label: str) -> list[str]:
    """Lines giving the range of each count over ``pts``."""
    lines = []
    for m in config.METHODS["test2"]:
        got = [p.iterations[m] for p in pts if p.iterations[m] is not None]
        missing = sum(1 for p in pts if p.iterations[m] is None)
        span = f"{min(got)} to {max(got)}" if got else "none reached"
        tail = f", {missing} not reached" if missing else ""
        lines.append(f"- {label} {_NAMES[m]}: {span}{tail}")
    return lines


def findings(pts: Sequence[Point]) -> list[str]:
    """The map's result in a few lines: the nearest point, how far it is, the target.

    ``map.md`` and docs/reproduction.md both quote these lines (a test holds the docs
    to them).
    """
    best = closest(pts)
    met = [p for p in pts if meets_target(p)]
    lines = [
        f"Nearest (score {best.score:.2f}): {setting_text(best)}.",
        "",
        f"- {_far(best)}.",
        f"- Test 1: Newton's last link keeps {_mm(best.clearance['newton'])} mm, gradient "
        f"descent's {_mm(best.clearance['gd'])} mm (paper: {_mm(PAPER_TABLE2['newton'])} "
        f"and {_mm(PAPER_TABLE2['gd'])}).",
    ]
    if met:
        lines.append(f"- {len(met)} of {len(pts)} grid points meet the target.")
    else:
        within_each = {m: sum(1 for p in pts if within(p.iterations[m], v))
                       for m, v in PAPER_TABLE4.items()}
        all_three = sum(1 for p in pts
                        if all(within(p.iterations[m], v) for m, v in PAPER_TABLE4.items()))
        lines.append(
            f"- **No grid point meets the target.** Of the {len(pts)} points, those with the "
            "count within 25 %: "
            + ", ".join(f"{_NAMES[m]} {n}" for m, n in within_each.items())
            + f"; all three at once: {all_three}."
        )
    return lines


def map_markdown(pts: Sequence[Point], plots: Sequence[str] = ()) -> str:
    """``map.md``: the sweep, the criterion, the nearest points, the target, the spread.

    Args:
        pts: Every grid point (:func:`points`).
        plots: File names of the heat maps, linked at the end.

    Returns:
        The Markdown text, ending with a newline.
    """
    ks, rs, ss = axes(pts)
    best = closest(pts)
    order = ranked(pts)
    default = default_point(pts)
    fmt = ", ".join
    lines = [
        f"# The paper's unknown gains on Tests 1 and 2 (`{SUITE}`)",
        "",
        f"Made by `python -m newtonapf.reproduce.papermap` from `runs.parquet`, the rows "
        f"`newtonapf bench suites/{SUITE}.toml` wrote. Every grid point runs the "
        "reproduction's five paper-step rows (`scenes/paper/test2_newton.toml`, "
        "`test2_gd.toml`, `test2_momentum.toml`, `test1_newton.toml`, `test1_gd.toml`) "
        "with every other setting as in those files.",
        "",
        f"- k_rep [J m]: {fmt(f'{v:g}' for v in ks)}",
        f"- rho1 [m]: {fmt(f'{v:g}' for v in rs)}",
        f"- alpha scale: {fmt(f'{v:g}' for v in ss)}; Newton's alpha [rad] "
        f"{fmt(f'{v:.4g}' for v in sorted({p.alpha['newton'] for p in pts}))}",
        f"- {len(pts)} grid points x {len(ROWS)} rows = {len(pts) * len(ROWS)} runs.",
        f"- Set at every point: {_fixed(pts)}.",
        "",
        "Step rule: one factor (the alpha scale) multiplies every row's alpha, so the "
        "reproduction's ratios hold at every point: in Test 2 gradient descent takes half "
        "of Newton's alpha and momentum a quarter; in Test 1 both methods take Newton's.",
        "",
        "Criterion: score = sum over Newton, gradient descent and momentum of "
        "log(ours / paper)^2, the squared log ratios of the Test 2 counts to Table 4's 55, "
        "18073 and 7928 (0 at the paper; a factor of 2 on one count adds 0.48). A point "
        "where a run stops short of the goal has no score. Target: all three counts within "
        "25 % of the paper's and Newton's Test 1 last-link clearance above gradient "
        "descent's.",
        "",
        f"## The {min(NEAREST, len(order))} nearest grid points",
        "",
        *_header(),
        *(_line(str(i + 1), p) for i, p in enumerate(order[:NEAREST])),
    ]
    if default is not None:
        lines.append(_line("defaults", default))
    lines += [
        _paper_line(),
        "",
        "Counts are iterations to the 0.02 m tolerance; safety cuts are summed over the "
        "five runs (steps that the continuous collision check had to shorten: without it "
        "they would have entered rho0).",
        "",
        "## Nearest point and target",
        "",
        *findings(pts),
    ]
    near = neighbours(pts, best)
    lines += [
        "",
        "## How chaotic the counts are",
        "",
        f"The {len(near)} grid points next to the nearest one (one step along any axis or "
        "diagonal) give:",
        "",
        *_spread(near, "around the nearest point,"),
    ]
    if default is not None:
        lines += _spread(neighbours(pts, default), "around the defaults,")
    lines += [
        "",
        "A fixed normalised step never settles: a count is the first iteration that "
        "happens to land in the tolerance ball, so a neighbouring setting can change it "
        "several-fold. Read every count as a property of its setting, not of the method.",
        "",
    ]
    if plots:
        lines += ["## Heat maps", ""]
        for plot in plots:
            lines += [f"![{Path(plot).stem}]({plot})", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- writing


def write_map(folder: Path | str) -> list[Path]:
    """Write ``map.md`` and its heat maps into ``folder``, from its ``runs.parquet``.

    Returns:
        The files written.
    """
    from newtonapf.reproduce.mapplots import write_heatmaps

    out = Path(folder)
    pts = read_points(out)
    plots = write_heatmaps(pts, closest(pts), out)
    (out / MAP).write_text(map_markdown(pts, [p.name for p in plots]))
    return [out / MAP, *plots]


def main(argv: list[str] | None = None) -> int:
    """Write the map of a finished ``paper_table4`` sweep."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", nargs="?", default=f"docs/bench/{SUITE}",
                   help="the sweep's --out folder (holds runs.parquet)")
    args = p.parse_args(argv)
    for path in write_map(args.folder):
        sys.stdout.write(f"wrote {path}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
