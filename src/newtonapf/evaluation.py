"""What an evaluation of a problem at one configuration gives: clearances and potential.

:class:`Evaluation` and :class:`Clearance` are the results of
:meth:`newtonapf.problem.Problem.evaluate`, on the reference path and on the compiled one
(:mod:`newtonapf.kernels.views` fills them from kernel outputs). They live apart from the
problem so that the kernels can build them without importing the problem that calls them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from newtonapf.geometry.proximity import Proximity
from newtonapf.kinematics.base import RobotState


@dataclass(frozen=True)
class Clearance:
    """How far every monitored pair is from its forbidden zone.

    Attributes:
        pairs: (L, M) ``rho - rho0`` of every link/obstacle pair [m].
        self_pairs: (P,) ``rho - rho0_self`` of every self-collision pair [m] (a lower
            bound for pairs the broad phase found far apart).
        joints: (nq,) distance of each joint to its nearer limit [rad]; (0,) for a
            robot without limits.
        joint_rho0: The joint-limit barrier's pole distance [rad] when the problem has a
            joint-limit field: a joint at or within it is unsafe (the barrier is
            infinite there). None without one: a joint may then rest on its limit.
    """

    pairs: np.ndarray
    self_pairs: np.ndarray
    joints: np.ndarray
    joint_rho0: float | None = None

    @cached_property
    def links(self) -> np.ndarray:
        """(L,) each link's minimum clearance to any obstacle [m]; inf with none."""
        if self.pairs.shape[1] == 0:
            return np.full(self.pairs.shape[0], np.inf)
        return self.pairs.min(axis=1)

    @cached_property
    def minimum(self) -> float:
        """The smallest metric clearance over obstacles and self pairs [m]."""
        m = np.inf
        if self.pairs.size:
            m = min(m, float(self.pairs.min()))
        if self.self_pairs.size:
            m = min(m, float(self.self_pairs.min()))
        return m

    @property
    def safe(self) -> bool:
        """No pair is at or inside its forbidden zone and no joint outside its limits."""
        if self.joints.size == 0:
            joints_ok = True
        elif self.joint_rho0 is None:
            joints_ok = bool(self.joints.min() >= 0.0)
        else:
            joints_ok = bool(self.joints.min() > self.joint_rho0)
        return self.minimum > 0.0 and joints_ok


@dataclass(frozen=True)
class Evaluation:
    """The potential and clearances at one configuration (no derivatives).

    Attributes:
        state: The robot at that configuration.
        prox: The distances there.
        value: Total potential [J]; +inf when not :attr:`Clearance.safe`.
        clearance: Clearances there.
    """

    state: RobotState
    prox: Proximity
    value: float
    clearance: Clearance


__all__ = ["Clearance", "Evaluation"]
