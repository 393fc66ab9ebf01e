"""Heat maps of the paper map (:mod:`newtonapf.reproduce.gridmap`), one PNG per quantity.

Each figure has one panel per alpha scale, rho1 across and k_rep up, every cell
annotated with its value. Counts and ratios are coloured by ``log10(ours / paper)`` on a
diverging scale, so white is the paper's value, red above it and blue below; a cell
where a run stopped short of the goal is grey and says why. Clearances are coloured on
a sequential scale in millimetres. The nearest point (the criterion's choice) is boxed,
and a star marks a cell whose run needed a safety cut. Figures are made with
matplotlib's object API and rendered by Agg (see :mod:`newtonapf.figstyle`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.patches import Rectangle

from newtonapf.figstyle import DPI, figure, styled
from newtonapf.reproduce.gridmap import Point, axes
from newtonapf.reproduce.tables import PAPER_TABLE2, PAPER_TABLE4

LOG_SPAN = 2.0
"""Half-width of the diverging colour scale in decades of ``ours / paper``."""


@dataclass(frozen=True)
class Quantity:
    """One heat map.

    Attributes:
        file: PNG file name.
        title: What the cells hold.
        value: The cell's value from its point, None where it has none.
        paper: The paper's value (the scale's centre), or None for a sequential scale.
        cut: The rows (``"test/method"``) whose safety cuts earn a cell its star.
        fmt: Cell text of a value.
        why: Cell text of a point without a value.
        label: The colour bar's label on a sequential scale.
        unit: Factor from the value to what the colour bar shows (1e3: m to mm).
    """

    file: str
    title: str
    value: Callable[[Point], float | None]
    paper: float | None
    cut: tuple[str, ...]
    fmt: Callable[[float], str]
    why: Callable[[Point], str]
    label: str = ""
    unit: float = 1.0


def _stop(methods: Sequence[str]) -> Callable[[Point], str]:
    def why(p: Point) -> str:
        return "\n".join(p.stops[m][:5] for m in methods if p.iterations[m] is None)

    return why


def _count(x: float) -> str:
    return f"{x:.0f}"


def _mm(x: float) -> str:
    return f"{1e3 * x:.1f}"


QUANTITIES: tuple[Quantity, ...] = (
    Quantity("newton_iterations.png", "Test 2: Newton's iterations to the goal",
             lambda p: p.iterations["newton"], PAPER_TABLE4["newton"], ("test2/newton",),
             _count, _stop(("newton",))),
    Quantity("gd_over_newton.png", "Test 2: gradient descent's iterations / Newton's",
             lambda p: p.ratio("gd"), PAPER_TABLE4["gd"] / PAPER_TABLE4["newton"],
             ("test2/newton", "test2/gd"), _count, _stop(("newton", "gd"))),
    Quantity("momentum_over_newton.png", "Test 2: momentum's iterations / Newton's",
             lambda p: p.ratio("momentum"), PAPER_TABLE4["momentum"] / PAPER_TABLE4["newton"],
             ("test2/newton", "test2/momentum"), _count, _stop(("newton", "momentum"))),
    Quantity("score.png", "Test 2: score, sum of log(ours / paper)^2 of the three counts",
             lambda p: p.score, None, ("test2/newton", "test2/gd", "test2/momentum"),
             lambda x: f"{x:.1f}", _stop(("newton", "gd", "momentum")), "score"),
    Quantity("test1_newton_clearance.png",
             f"Test 1: Newton's last-link clearance [mm] (paper {_mm(PAPER_TABLE2['newton'])})",
             lambda p: p.clearance["newton"], None, ("test1/newton",), _mm, lambda _p: "",
             "clearance [mm]", 1e3),
    Quantity("test1_gd_clearance.png",
             f"Test 1: gradient descent's last-link clearance [mm] "
             f"(paper {_mm(PAPER_TABLE2['gd'])})",
             lambda p: p.clearance["gd"], None, ("test1/gd",), _mm, lambda _p: "",
             "clearance [mm]", 1e3),
    Quantity("test1_clearance_gap.png",
             "Test 1: Newton's last-link clearance minus gradient descent's [mm] "
             f"(paper {_mm(PAPER_TABLE2['newton'] - PAPER_TABLE2['gd'])})",
             lambda p: p.clearance["newton"] - p.clearance["gd"], 0.0,
             ("test1/newton", "test1/gd"), _mm, lambda _p: ""),
)
"""Every heat map :func:`write_heatmaps` draws, in order."""


def cube(pts: Sequence[Point], value: Callable[[Point], float | None]) -> np.ndarray:
    """(n_k_rep, n_rho1, n_alpha_scale) values over the grid; NaN where there is none."""
    ks, rs, ss = axes(pts)
    out = np.full((len(ks), len(rs), len(ss)), np.nan)
    for p in pts:
        v = value(p)
        if v is not None:
            s = p.setting
            out[ks.index(s.k_rep), rs.index(s.rho1), ss.index(s.alpha_scale)] = v
    return out


def _colour(q: Quantity, values: np.ndarray) -> tuple[np.ndarray, Normalize, str, str]:
    """(what is coloured, its norm, colormap, colour bar label)."""
    finite = values[np.isfinite(values)]
    if q.paper is None:
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        lo, hi = q.unit * lo, q.unit * hi
        return (q.unit * values, Normalize(lo, hi if hi > lo else lo + 1.0), "viridis",
                q.label)
    if q.paper == 0.0:  # a difference: diverging about 0, in mm
        span = float(np.abs(finite).max()) if finite.size else 1.0
        return (1e3 * values, Normalize(-1e3 * span, 1e3 * span), "RdBu_r",
                "Newton - gradient descent [mm]")
    with np.errstate(divide="ignore", invalid="ignore"):
        shown = np.log10(values / q.paper)
    label = f"log10(ours / paper), paper = {q.paper:.0f}"
    return shown, Normalize(-LOG_SPAN, LOG_SPAN), "RdBu_r", label


@styled
def heatmap(pts: Sequence[Point], q: Quantity, chosen: Point, path: Path) -> Path:
    """Draw quantity ``q`` over the grid, one panel per alpha scale; returns ``path``."""
    ks, rs, ss = axes(pts)
    values = cube(pts, q.value)
    shown, norm, cmap, label = _colour(q, values)
    by_cell = {(ks.index(p.setting.k_rep), rs.index(p.setting.rho1),
                ss.index(p.setting.alpha_scale)): p for p in pts}
    cols = min(len(ss), 4)
    rows = math.ceil(len(ss) / cols)
    fig = figure(1.2 + cols * (0.9 + 0.42 * len(rs)), 1.1 + rows * (0.8 + 0.3 * len(ks)), DPI)
    panels = fig.subplots(rows, cols, squeeze=False)
    image = None
    for n, ax in enumerate(panels.flat):
        if n >= len(ss):
            ax.set_visible(False)
            continue
        image = ax.imshow(np.ma.masked_invalid(shown[:, :, n]), origin="lower", aspect="auto",
                          cmap=cmap, norm=norm, interpolation="nearest")
        ax.set_facecolor("0.82")
        for i in range(len(ks)):
            for j in range(len(rs)):
                p = by_cell.get((i, j, n))
                if p is None:
                    continue
                v = values[i, j, n]
                text = q.fmt(v) if np.isfinite(v) else q.why(p)
                if any(p.cuts[c] for c in q.cut):
                    text += "*"
                level = norm(shown[i, j, n]) if np.isfinite(shown[i, j, n]) else 0.5
                dark = abs(level - 0.5) > 0.3 if q.paper is not None else level < 0.35
                ax.text(j, i, text, ha="center", va="center", fontsize=6,
                        color="white" if dark else "black")
                if p is chosen:
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=1.6,
                                           ec="black"))
        alpha = next((p.alpha["newton"] for p in pts if p.setting.alpha_scale == ss[n]), 0.0)
        ax.set_title(f"alpha scale {ss[n]:.4g}\nNewton's alpha {alpha:.4g} rad", fontsize=8)
        ax.set_xticks(np.arange(len(rs)), [f"{v:g}" for v in rs], rotation=90)
        ax.set_yticks(np.arange(len(ks)), [f"{v:g}" for v in ks])
        ax.set_xlabel("rho1 [m]")
        ax.set_ylabel("k_rep [J m]")
        ax.grid(False)
    if image is not None:
        fig.colorbar(image, ax=panels, label=label, shrink=0.8)
    fig.suptitle(f"{q.title}\nboxed: the nearest point; *: a safety cut; grey: no value")
    fig.savefig(path, dpi=DPI, facecolor="white")
    fig.clear()
    return path


def write_heatmaps(pts: Sequence[Point], chosen: Point, out_dir: Path | str) -> list[Path]:
    """Every map of :data:`QUANTITIES` into ``out_dir``; returns the paths in order."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [heatmap(pts, q, chosen, out / q.file) for q in QUANTITIES]
