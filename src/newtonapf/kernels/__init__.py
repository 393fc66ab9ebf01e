"""The compiled (numba) hot path.

Selected with ``NEWTONAPF_KERNELS``: ``numba``, the default, or ``numpy`` for the
readable reference path.

:func:`compile_problem` returns an object with ``evaluate(q, value) -> Evaluation`` and
``model(ev, hessian) -> Model`` that :class:`newtonapf.problem.Problem` delegates to, or
None when the problem is not covered by the kernels (it then uses the reference path).
"""

from __future__ import annotations

import os
from typing import Any

from newtonapf.errors import UnknownNameError

BACKENDS = ("numba", "numpy")


def backend_name() -> str:
    """The backend asked for by ``NEWTONAPF_KERNELS`` (default ``numba``)."""
    name = os.environ.get("NEWTONAPF_KERNELS", "numba").strip().lower() or "numba"
    if name not in BACKENDS:
        raise UnknownNameError("NEWTONAPF_KERNELS", name, BACKENDS)
    return name


def compile_problem(problem: Any) -> Any | None:
    """The compiled evaluator of ``problem``, or None for the reference path."""
    return None
