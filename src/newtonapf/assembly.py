"""Eqs. 3 and 4: every field's task-space terms into one joint-space model."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from newtonapf.fields.field import Terms


@dataclass(frozen=True)
class Model:
    """The local quadratic model of the potential at one configuration.

    The Hessian is kept factored as ``H = B^T (D B)`` (plus the optional curvature term),
    where B stacks every active task Jacobian and D is block-diagonal with the task
    Hessians. Its rank is at most K, which is usually far below nq; the Newton step uses
    that (see :mod:`newtonapf.solver.newton`).

    Attributes:
        value: Total potential [J].
        g: (nq,) joint-space gradient, ``sum J^T grad u`` (eq. 4).
        rows: (K, nq) stacked task Jacobians B.
        drows: (K, nq) the same rows premultiplied by their task Hessians, D B.
        curvature: (nq, nq) arm-curvature term, or None for the paper's Hessian.
        scale: Trace of the goal fields' joint-space Hessian ``sum J^T hess J`` [J/rad^2]:
            the curvature scale that damping is measured against.
        h: (nq, nq) ``B^T (D B)`` already assembled (symmetric), by the compiled path;
            None to form it from the rows on demand.
    """

    value: float
    g: np.ndarray
    rows: np.ndarray
    drows: np.ndarray
    curvature: np.ndarray | None = None
    scale: float = 1.0
    h: np.ndarray | None = None

    def restricted(self, free: np.ndarray) -> Model:
        """The model over the joints in ``free`` (a (nq,) mask), the others held still."""
        curvature = None if self.curvature is None else self.curvature[np.ix_(free, free)]
        h = None if self.h is None else self.h[np.ix_(free, free)]
        return Model(
            self.value, self.g[free], self.rows[:, free], self.drows[:, free], curvature,
            self.scale, h,
        )

    @property
    def hessian(self) -> np.ndarray:
        """(nq, nq) ``sum J^T hess u J`` (eq. 3), plus the curvature term if present.

        A fresh array every time: callers may modify it.
        """
        if self.h is not None:
            h = self.h.copy()
        else:
            h = self.rows.T @ self.drows
            h = 0.5 * (h + h.T)
        return h if self.curvature is None else h + self.curvature


class LazyModel(Model):
    """A :class:`Model` whose value, g and scale are known, and the rest computed if asked.

    The fused planning iteration (:mod:`newtonapf.kernels.iteration`) keeps B, D B and H
    inside its kernel; the run loop reads only g. Anything that asks for ``rows``,
    ``drows`` or ``h`` gets them from ``compute``, called once.

    Args:
        value: Total potential [J].
        g: (nq,) gradient [J/rad].
        scale: See :attr:`Model.scale`.
        compute: Returns the full :class:`Model` at the same configuration.
    """

    def __init__(self, value: float, g: np.ndarray, scale: float,
                 compute: Callable[[], Model]) -> None:  # noqa: D107
        d = self.__dict__
        d.update(value=value, g=g, curvature=None, scale=scale)
        d["_compute"] = compute

    def _full(self) -> Model:
        d = self.__dict__
        if "_model" not in d:
            d["_model"] = d["_compute"]()
        return d["_model"]

    @property
    def rows(self) -> np.ndarray:  # type: ignore[override]
        """See :attr:`Model.rows`."""
        return self._full().rows

    @property
    def drows(self) -> np.ndarray:  # type: ignore[override]
        """See :attr:`Model.drows`."""
        return self._full().drows

    @property
    def h(self) -> np.ndarray | None:  # type: ignore[override]
        """See :attr:`Model.h`."""
        return self._full().h


def assemble(
    terms: list[Terms], nq: int, full: bool = False, n_goal: int = 1, hessian: bool = True
) -> Model:
    """Sum fields' contributions into g and the factored H.

    Args:
        terms: Contributions of the fields with active control points, goal fields
            first.
        nq: Number of joints.
        full: Whether the terms carry curvature, to be added to H.
        n_goal: How many leading terms are goal fields, for :attr:`Model.scale`.
        hessian: Build the Hessian rows; gradient methods need only g.
    """
    g = np.zeros(nq)
    rows, drows = [], []
    value, scale = 0.0, 0.0
    curvature = np.zeros((nq, nq)) if full else None
    for i, t in enumerate(terms):
        value += t.value
        g += np.einsum("mkn,mk->n", t.jac, t.grad)
        if not hessian:
            continue
        b = t.jac.reshape(-1, nq)
        db = np.matmul(t.hess, t.jac).reshape(-1, nq)
        rows.append(b)
        drows.append(db)
        if i < n_goal:
            scale += float(np.einsum("kn,kn->", b, db))
        if full and t.curvature is not None:
            curvature += t.curvature
    if rows:
        b = rows[0] if len(rows) == 1 else np.concatenate(rows)
        db = drows[0] if len(drows) == 1 else np.concatenate(drows)
    else:
        b = db = np.zeros((0, nq))
    return Model(value, g, b, db, curvature, scale if scale > 0 else 1.0)
