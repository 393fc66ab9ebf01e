"""The robot interface that fields, geometry and solvers are written against.

A robot is a kinematic tree of ``nq`` joints whose bodies are covered by ``L`` capsules
("links"). A :class:`RobotState` is the robot at one configuration: it computes forward
kinematics once and answers every question the engine asks at that configuration.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.shapes import Capsule

MAX_LINKS = 100_000
"""Most links a generated chain may have: a bound against typos such as ``1e9``, far
beyond what a run can handle (a 2000-link chain takes minutes an iteration)."""


def check_link_count(n: object, key: str = "robot.links") -> int:
    """``n`` as a link count: an integer in ``[2, MAX_LINKS]``.

    Raises:
        InputError: Naming ``key``.
    """
    if (
        isinstance(n, (bool, np.bool_))
        or not isinstance(n, (int, np.integer))
        or not 2 <= n <= MAX_LINKS
    ):
        raise InputError(key, f"must be an integer >= 2 (and at most {MAX_LINKS}), got {n!r}")
    return int(n)


class RobotState(ABC):
    """The robot at one configuration; ``q`` is read-only.

    Attributes:
        q: (nq,) joint configuration [rad].
        seg_a: (L, d) world start point of each link capsule's axis [m].
        seg_b: (L, d) world end point of each link capsule's axis [m].
        p_world_ee: (d,) world position of the end effector (goal frame) [m].
    """

    q: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    p_world_ee: np.ndarray

    @abstractmethod
    def point_jacobians(self, links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Position Jacobians of points rigidly attached to links.

        Args:
            links: (m,) index of the link each point belongs to.
            points: (m, d) world positions of the points [m].

        Returns:
            (m, d, nq) Jacobians, ``dp/dq`` [m/rad].
        """

    @abstractmethod
    def point_curvature(
        self, links: np.ndarray, points: np.ndarray, forces: np.ndarray
    ) -> np.ndarray:
        """Arm-curvature term ``sum_m f_m . d2 p_m / dq2`` for points fixed on links.

        This is the part of the true joint-space Hessian that eq. 3 of the paper leaves
        out: ``d/dq (J^T f) = J^T (df/dp) J + point_curvature``.

        Args:
            links: (m,) link index of each point.
            points: (m, d) world positions [m].
            forces: (m, d) Cartesian gradients at the points [J/m].

        Returns:
            (nq, nq) symmetric matrix [J/rad^2].
        """

    @abstractmethod
    def ee_jacobian(self) -> np.ndarray:
        """(d, nq) position Jacobian of the end effector [m/rad]."""

    @abstractmethod
    def ee_curvature(self, force: np.ndarray) -> np.ndarray:
        """(nq, nq) ``force . d2 p_ee / dq2`` for a (d,) gradient at the end effector."""


class OrientedState(RobotState):
    """A state whose goal frame also has an orientation (spatial robots).

    Attributes:
        R_world_ee: (3, 3) rotation of the goal frame in the world.
    """

    R_world_ee: np.ndarray

    @abstractmethod
    def ee_angular_jacobian(self) -> np.ndarray:
        """(3, nq) angular-velocity Jacobian of the goal frame, world axes [1/s per rad/s]."""


class Robot(ABC):
    """A kinematic model with capsule links.

    Attributes:
        nq: Number of joints.
        dim: Workspace dimension, 2 or 3.
        radii: (L,) capsule radius of each link [m].
        lower: (nq,) lower joint limits [rad], ``-inf`` where there is none.
        upper: (nq,) upper joint limits [rad], ``+inf`` where there is none.
        self_pairs: (P, 2) link pairs checked for self-collision (non-adjacent, not
            allowed to touch).
    """

    nq: int
    dim: int
    radii: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    self_pairs: np.ndarray

    link_names: tuple[str, ...] = ()

    in_world: bool = False
    """Whether a :class:`~newtonapf.geometry.proximity.World` was built on the robot: its
    link tables are then copied there (and into the problem, the compiled kernels and a
    Controller's fused tick), so :meth:`attach` and :meth:`detach` refuse."""

    def mark_in_world(self) -> None:
        """Freeze the link tables (called by the World built on the robot)."""
        self.in_world = True

    def _check_unlocked(self, what: str) -> None:
        if self.in_world:
            raise InputError(
                f"Robot.{what}", "the robot is already in a World, whose problem, kernels "
                "and Controller copied its link tables; take robot.copy(), change that, and "
                "build the World, Problem and Controller again")

    def attach(self, frame: str, shape: object, pose: object = None,
               name: str | None = None) -> str:
        """Add a tool or held object rigid with ``frame``; see the spatial robots'.

        Raises:
            InputError: Always, here: only spatial robots
                (:class:`~newtonapf.kinematics.pinocchio_robot.PinocchioRobot`) take
                attachments.
        """
        raise InputError("Robot.attach", f"a {type(self).__name__} takes no attachments; "
                         "they need a spatial robot (robot.type = \"urdf\" or \"chain\")")

    def detach(self, name: str) -> None:
        """Remove an attachment; see :meth:`attach`.

        Raises:
            InputError: Always, here.
        """
        raise InputError("Robot.detach", f"a {type(self).__name__} has no attachments")

    def link_name(self, i: int) -> str:
        """Name of link capsule ``i`` for messages: its model name, else ``link i+1``."""
        return self.link_names[i] if self.link_names else f"link {i + 1}"

    @property
    def n_links(self) -> int:
        """Number of link capsules ``L``."""
        return int(self.radii.shape[0])

    @property
    def has_limits(self) -> bool:
        """Whether any joint has a finite limit."""
        return bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())

    @abstractmethod
    def state(self, q: np.ndarray) -> RobotState:
        """Forward kinematics at ``q`` (nq,) [rad]."""

    def link_shapes(self, state: RobotState) -> list[Capsule]:
        """The L link capsules at ``state``, in link order, for drawing.

        Planar robots give 2-D capsules in their plane (z = 0 when lifted to 3-D).

        Args:
            state: The robot at some configuration (from :meth:`state`).
        """
        return [
            Capsule(a, b, r) for a, b, r in zip(state.seg_a, state.seg_b, self.radii, strict=True)
        ]

    def reach_bound(self) -> tuple[np.ndarray, float] | None:
        """A ball that holds the goal frame's origin at every configuration.

        Returns:
            ``(center, radius)``: (d,) world centre [m] and radius [m], conservative
            (never smaller than the true reach); None when the robot cannot say, and no
            goal is then refused for its distance.
        """
        return None

    def ee_links(self) -> tuple[np.ndarray, np.ndarray]:
        """The link capsules rigid with the goal frame, and how far it is from each.

        Returns:
            ``(links, offsets)``: (k,) capsule indices and (k,) distance [m] from the goal
            frame's origin to each capsule's axis (0 when it is on the axis). Empty when
            the robot cannot say.
        """
        return np.zeros(0, dtype=int), np.zeros(0)

    @abstractmethod
    def motion_bound(self, dq: np.ndarray, state: RobotState | None = None) -> np.ndarray:
        """Bound on how fast each link can move along the joint path ``q + t dq``.

        Args:
            dq: (nq,) joint displacement [rad], travelled for ``t`` in [0, 1].
            state: The robot at the start of the path. Without it the bound must hold
                from any start configuration; with it, it may be tighter but must hold
                along the path from that state.

        Returns:
            (L,) upper bound on the speed ``|dp/dt|`` of any point of each link's axis
            for ``t`` in [0, 1] [m per unit t], hence on its displacement.
        """
