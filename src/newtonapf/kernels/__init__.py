"""The compiled (numba) hot path.

Selected with ``NEWTONAPF_KERNELS``: ``numba``, the default, or ``numpy`` for the
readable reference path.

:func:`compile_problem` returns an object with ``evaluate(q, value) -> Evaluation`` and
``model(ev, hessian) -> Model`` that :class:`newtonapf.problem.Problem` delegates to, or
None when the problem is not covered by the kernels (it then uses the reference path).
See ``docs/kernels.md`` for what is covered.
"""

from __future__ import annotations

import os
from typing import Any

from newtonapf.errors import UnknownNameError
from newtonapf.kernels import cache as _cache

BACKENDS = ("numba", "numpy")

# Before numba is imported anywhere through this package.
_cache.configure()


def backend_name() -> str:
    """The backend asked for by ``NEWTONAPF_KERNELS`` (default ``numba``)."""
    name = os.environ.get("NEWTONAPF_KERNELS", "numba").strip().lower() or "numba"
    if name not in BACKENDS:
        raise UnknownNameError("NEWTONAPF_KERNELS", name, BACKENDS)
    return name


def compile_problem(problem: Any) -> Any | None:
    """The compiled evaluator of ``problem``, or None for the reference path.

    The kernels are compiled (or loaded from the cache) here, by a warm-up call, never
    inside the run loop. Each family (planar, spatial) is compiled the first time a
    problem needs it, once for the install; compiling one (its cache cold, or stale
    after an upgrade) prints one line on stderr that names it, once per process.
    """
    if backend_name() == "numpy":
        return None
    from newtonapf.kernels import linalg
    from newtonapf.kernels.planar_problem import PlanarKernel
    from newtonapf.kernels.spatial_problem import SpatialKernel

    # The Newton direction runs compiled on every numba problem, covered or not.
    for cls in (PlanarKernel, SpatialKernel):
        if cls.supports(problem):
            break
    else:
        _warm_linalg(linalg)
        return None
    kernel = cls(problem)
    family = _FAMILIES.get(cls.__name__, cls.__name__)
    if not _warm(kernel) and not all(
        _cache.is_cached(k) for k in [*kernel.kernels(), *linalg.kernels()]
    ):
        _cache.announce_compile(family)
    kernel.warm_up()
    _warm_linalg(linalg, family)  # compiled with the family: its notice says it already
    _WARM.add(type(kernel))
    return kernel


def _warm_linalg(linalg: Any, family: str = "Newton direction") -> None:
    """Compile or load the Newton direction's kernels once per process, outside any timing.

    Args:
        linalg: The module :mod:`newtonapf.kernels.linalg`.
        family: The family whose notice covers them, when they are compiled with one.
    """
    if "linalg" in _WARM_NAMES:
        return
    if not all(_cache.is_cached(k) for k in linalg.kernels()):
        _cache.announce_compile(family)
    linalg.warm_up()
    _WARM_NAMES.add("linalg")


_WARM_NAMES: set[str] = set()

_FAMILIES = {"PlanarKernel": "planar", "SpatialKernel": "spatial"}
"""The kernel family of each evaluator, as the compile notice names it."""


_WARM: set[type] = set()


def _warm(kernel: Any) -> bool:
    """Whether this process has already compiled or loaded ``kernel``'s functions."""
    return type(kernel) in _WARM
