"""The engine's result types, filled from kernel outputs without recomputation.

:class:`~newtonapf.problem.Evaluation` and :class:`~newtonapf.problem.Clearance` are
frozen dataclasses; these helpers build them directly from arrays the kernel already
has (including :class:`Clearance`'s cached per-link minima). The
:class:`~newtonapf.geometry.proximity.Proximity` of a compiled evaluation is computed
by the reference path only if something asks for it (the compiled fields never do).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from newtonapf.evaluation import Clearance, Evaluation
from newtonapf.geometry.proximity import Proximity


def _defaults(cls: type) -> dict:
    """Default values of a dataclass's fields, so fields added later are never missing."""
    return {f.name: f.default for f in dataclasses.fields(cls)
            if f.default is not dataclasses.MISSING}


_CLEARANCE_DEFAULTS = _defaults(Clearance)
_EVALUATION_DEFAULTS = _defaults(Evaluation)


def make_clearance(pairs: np.ndarray, self_pairs: np.ndarray, joints: np.ndarray,
                   joint_rho0: float | None, links: np.ndarray, minimum: float) -> Clearance:
    """A :class:`Clearance` with its ``links`` and ``minimum`` already known."""
    c = object.__new__(Clearance)
    d = c.__dict__
    d.update(_CLEARANCE_DEFAULTS)
    d["pairs"] = pairs
    d["self_pairs"] = self_pairs
    d["joints"] = joints
    d["joint_rho0"] = joint_rho0
    d["links"] = links
    d["minimum"] = float(minimum)
    return c


def make_evaluation(state: Any, prox: Any, value: float, clearance: Clearance) -> Evaluation:
    """An :class:`Evaluation` of its four parts."""
    ev = object.__new__(Evaluation)
    d = ev.__dict__
    d.update(_EVALUATION_DEFAULTS)
    d["state"] = state
    d["prox"] = prox
    d["value"] = value
    d["clearance"] = clearance
    return ev


class KernelProximity(Proximity):
    """The :class:`Proximity` of a compiled evaluation, computed on first access.

    Its fields are those of the reference query at the same state (with the problem's
    reaches), so code written against the reference path (tests, a user's own field,
    plotting) sees what it always saw.
    """

    def __init__(self, problem: Any, state: Any) -> None:  # noqa: D107
        self.__dict__["_problem"] = problem
        self.__dict__["_state"] = state

    def __getattr__(self, name: str) -> Any:
        if name not in Proximity.__dataclass_fields__:
            raise AttributeError(name)
        d = self.__dict__
        p = d["_problem"]
        ref = p.world.proximity(d["_state"], p._reach, p._self_reach)
        for key in Proximity.__dataclass_fields__:
            d[key] = getattr(ref, key)
        return d[name]

    def __repr__(self) -> str:
        return "KernelProximity(lazy)"
