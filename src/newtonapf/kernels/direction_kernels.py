"""The Newton direction's kernels as one unit, for the warm-up and the compile notice.

Both policies' directions: the safeguarded rule (:mod:`newtonapf.kernels.linalg`) and
the paper policy's damped least squares (:mod:`newtonapf.kernels.dls`).
"""

from __future__ import annotations

from newtonapf.kernels import dls, linalg


def kernels() -> list:
    """Every njit function of the Newton direction."""
    return [*linalg.kernels(), *dls.kernels()]


def warm_up() -> None:
    """Compile (or load from the cache) every one of them now, outside any timing."""
    linalg.warm_up()
    dls.warm_up()
