"""The look shared by every matplotlib figure newtonapf writes.

One rcParams set (:data:`HOUSE_STYLE`), applied around a figure function by
:func:`styled`, and :func:`figure` for a white constrained-layout figure. Figures are
made with matplotlib's object API and the Agg canvas, never pyplot, so nothing needs a
display.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import matplotlib as mpl
from matplotlib.figure import Figure

DPI = 120
"""Resolution of every PNG [dots per inch]."""

HOUSE_STYLE: dict[str, Any] = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "savefig.dpi": DPI,
    "figure.dpi": DPI,
    "savefig.facecolor": "white",
    "figure.facecolor": "white",
}
"""rcParams of every figure."""

_F = TypeVar("_F", bound=Callable[..., Any])


def styled(func: _F) -> _F:
    """Run a figure function under :data:`HOUSE_STYLE`."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with mpl.rc_context(HOUSE_STYLE):
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def figure(width: float, height: float, dpi: float = DPI) -> Figure:
    """A white figure of ``width`` x ``height`` inches [in] with constrained layout."""
    return Figure(figsize=(width, height), dpi=dpi, layout="constrained")
