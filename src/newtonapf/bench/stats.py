"""Statistics of a sweep: binomial confidence intervals and percentiles of partial columns.

A sweep's columns have holes: a run that failed has no iteration count, a plan run has no
``time_to_goal``. :func:`present` drops them (None and NaN) once, and :func:`percentile`
works on what is left. :func:`wilson_interval` is the score interval of a success rate; it
stays inside [0, 1] and is honest at 0 and n successes, where the normal approximation
collapses to a point.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from newtonapf.errors import InputError

Z_95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``.

    With ``p = successes / n``, the interval is
    ``(p + z^2 / 2n +- z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)``.

    Args:
        successes: Number of successes, ``0 <= successes <= n``.
        n: Number of trials, ``>= 0``. With no trials the interval is the whole of [0, 1].
        z: Standard normal quantile of the two-sided level (default 95 %), ``> 0``.

    Returns:
        ``(low, high)``, both in [0, 1], as fractions (not percent).

    Raises:
        InputError: If the counts are negative, not integers, or ``successes > n``, or if
            ``z`` is not a positive number.
    """
    for name, value in (("successes", successes), ("n", n)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise InputError(f"stats.{name}", f"must be an integer, got {value!r}")
        if value < 0:
            raise InputError(f"stats.{name}", f"must be >= 0, got {value}")
    if successes > n:
        raise InputError("stats.successes", f"must be <= n = {n}, got {successes}")
    if not (isinstance(z, (int, float)) and math.isfinite(z) and z > 0):
        raise InputError("stats.z", f"must be a positive number, got {z!r}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    denominator = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denominator
    # The ends are exact at 0 and n successes; rounding must not push them past [0, 1].
    low = 0.0 if successes == 0 else max(0.0, center - half)
    high = 1.0 if successes == n else min(1.0, center + half)
    return low, high


def is_missing(value: Any) -> bool:
    """Whether a cell is a hole: None, or a float NaN (pyarrow and pandas give either)."""
    if value is None:
        return True
    try:
        return bool(np.isnan(value))
    except (TypeError, ValueError):  # strings and other non-numbers are values
        return False


def present(values: Iterable[float | None]) -> np.ndarray:
    """The values with None and NaN dropped, as a float array (N,), order kept."""
    return np.array([float(v) for v in values if not is_missing(v)], dtype=float)


def percentile(values: Iterable[float | None], p: float) -> float | None:
    """The ``p``-th percentile of ``values`` with None and NaN dropped.

    Uses linear interpolation between order statistics (NumPy's default method).

    Args:
        values: Numbers; None and NaN are ignored.
        p: Percentile in [0, 100], e.g. 50 for the median.

    Returns:
        The percentile, or None when no value is left.

    Raises:
        InputError: If ``p`` is outside [0, 100].
    """
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 100.0:
        raise InputError("stats.p", f"must be a percentile in [0, 100], got {p!r}")
    data = present(values)
    if data.size == 0:
        return None
    return float(np.percentile(data, p))
