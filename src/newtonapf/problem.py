"""A planning problem: robot, world and fields, evaluated at configurations."""

from __future__ import annotations

import math
import warnings

import numpy as np

from newtonapf.assembly import Model, assemble
from newtonapf.checks import check_problem
from newtonapf.errors import CollisionAtStartError, InputError, JointLimitWarning
from newtonapf.evaluation import Clearance, Evaluation
from newtonapf.fields.attraction import PositionAttraction
from newtonapf.fields.field import Field
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion
from newtonapf.geometry.proximity import World
from newtonapf.kernels import compile_problem
from newtonapf.kinematics.base import Robot, RobotState
from newtonapf.validation import check_configuration, real


def _pole(fields: list[Field], kind: type, given: float | None, name: str) -> float | None:
    """``given``, or else the forbidden distance of the fields of type ``kind`` (0: none).

    A value given is returned as it is: :func:`~newtonapf.checks.check_problem` refuses
    it when it differs from a field's barrier.
    """
    if given is not None:
        return given
    poles = sorted({f.barrier.rho0 for f in fields if isinstance(f, kind)})
    if len(poles) > 1:
        raise InputError(f"Problem.{name}", f"the {kind.__name__} fields disagree, with rho0 = "
                         f"{', '.join(f'{p:g}' for p in poles)} m; give them one rho0")
    return poles[0] if poles else 0.0


class Problem:
    """Reach a goal among obstacles: the total potential u = u_att + sum u_rep.

    Args:
        robot: The robot.
        world: Obstacles and self-collision pairs.
        attraction: The goal field.
        fields: Repulsion fields (obstacles, self-collision, joint limits). Exactly these
            are summed: a robot with joint limits and no :class:`JointLimitRepulsion`
            here gets a :class:`~newtonapf.errors.JointLimitWarning` (the step check
            still keeps every configuration within the limits).
        rho0: Forbidden distance for link/obstacle pairs [m]. None (the default) takes
            it from the :class:`ObstacleRepulsion` field's barrier, 0 without one; a
            value given must equal that barrier's.
        self_rho0: Forbidden distance for self-collision pairs [m]. None (the default)
            takes it from the :class:`SelfCollisionRepulsion` field's barrier, 0 without
            one; a value given must equal that barrier's.
        full_hessian: Add the arm-curvature term to eq. 3's Hessian.
        goal_fields: Further goal terms besides the position attraction (an
            orientation goal); they always contribute, like the attraction.

    Raises:
        InputError: When the parts disagree (see :func:`newtonapf.checks.check_problem`).
    """

    def __init__(
        self,
        robot: Robot,
        world: World,
        attraction: PositionAttraction,
        fields: list[Field],
        rho0: float | None = None,
        self_rho0: float | None = None,
        full_hessian: bool = False,
        goal_fields: tuple[Field, ...] = (),
    ) -> None:
        self.robot = robot
        self.world = world
        self.attraction = attraction
        self.goal_fields = [attraction, *goal_fields]
        self.fields = [*self.goal_fields, *fields]
        self.rho0 = real(_pole(fields, ObstacleRepulsion, rho0, "rho0"), "Problem.rho0", "m",
                         ge=0)
        self.self_rho0 = real(_pole(fields, SelfCollisionRepulsion, self_rho0, "self_rho0"),
                              "Problem.self_rho0", "m", ge=0)
        self.full_hessian = full_hessian
        # Pairs near a forbidden zone need exact distances even with no field asking
        # for them: a broad-phase lower bound must never raise a false alarm.
        margin = 1e-9
        self._reach = max(max((f.reach for f in self.fields), default=0.0),
                          self.rho0 * (1 + margin) + margin)
        self._self_reach = max(max((f.self_reach for f in self.fields), default=0.0),
                               self.self_rho0 * (1 + margin) + margin)
        self._has_limits = robot.has_limits
        limit_poles = [f.barrier.rho0 for f in self.fields if isinstance(f, JointLimitRepulsion)]
        self.joint_rho0: float | None = max(limit_poles) if limit_poles else None
        check_problem(self)
        if robot.has_limits and not limit_poles:
            warnings.warn(JointLimitWarning(
                "the robot has joint limits but the problem has no JointLimitRepulsion: "
                "steps stop at a limit and a run may stall against one; add "
                "JointLimitRepulsion(Barrier(0.0, 0.15, k), robot.lower, robot.upper)"
            ), stacklevel=2)
        self._kernel = compile_problem(self)

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self.robot.nq

    def evaluate(self, q: np.ndarray, value: bool = True) -> Evaluation:
        """Forward kinematics, distances, clearances and potential at ``q`` (nq,) [rad].

        Args:
            q: (nq,) configuration [rad].
            value: Sum the fields' potentials; without it ``value`` is 0 where safe (the
                continuous collision check needs only clearances).
        """
        if self._kernel is not None:
            return self._kernel.evaluate(q, value)
        q = check_configuration(self, q)
        state = self.robot.state(q)
        prox = self.world.proximity(state, self._reach, self._self_reach)
        clearance = Clearance(
            prox.obstacle_rho - self.rho0,
            prox.self_rho - self.self_rho0,
            self.joint_margins(state.q),
            self.joint_rho0,
        )
        if not clearance.safe:
            u = np.inf
        elif value:
            u = float(sum(f.value(state, prox) for f in self.fields))
        else:
            u = 0.0
        return Evaluation(state, prox, u, clearance)

    def goal_error(self, state: RobotState) -> tuple[float, float]:
        """(position error [m], orientation error [rad]) of the goal frame at ``state``.

        The orientation error is 0 when no goal field has an orientation.
        """
        e = self.attraction.error(state)
        pos = math.sqrt(float(e @ e))
        if len(self.goal_fields) == 1:
            return pos, 0.0
        ang = max((float(f.angle(state)) for f in self.goal_fields[1:] if hasattr(f, "angle")),
                  default=0.0)
        return pos, ang

    def set_goal(
        self, position: np.ndarray | None = None, orientation: np.ndarray | None = None
    ) -> None:
        """Retarget the goal between ticks or solves, without rebuilding anything.

        Args:
            position: (d,) new goal position of the goal frame [m], or None to keep it.
            orientation: New goal orientation, a (w, x, y, z) quaternion or a (3, 3)
                rotation, or None to keep it; only for a problem with an orientation goal.

        Raises:
            InputError: On a wrong shape or non-finite value, or an orientation for a
                problem without an orientation goal.
        """
        from newtonapf.fields.orientation import OrientationAttraction

        if orientation is not None:
            fields = [f for f in self.goal_fields if isinstance(f, OrientationAttraction)]
            if not fields:
                raise InputError("goal.orientation", "this problem has no orientation goal")
            rotation = OrientationAttraction(orientation, fields[0].k_ori).R_world_goal
        if position is not None:
            p = np.asarray(position, dtype=float)
            if p.shape != (self.robot.dim,) or not np.all(np.isfinite(p)):
                raise InputError(
                    "goal.position", f"must be {self.robot.dim} finite numbers [m]"
                )
            self.attraction.goal = p
        if orientation is not None:
            for f in fields:
                f.R_world_goal = rotation

    def joint_margins(self, q: np.ndarray) -> np.ndarray:
        """(nq,) distance of each joint to its nearer hard limit [rad]; (0,) without any."""
        if not self._has_limits:
            return np.zeros(0)
        return np.minimum(q - self.robot.lower, self.robot.upper - q)

    def model(self, ev: Evaluation, hessian: bool = True) -> Model:
        """The gradient g and the factored H at an evaluated configuration.

        Args:
            ev: The evaluation at the configuration.
            hessian: Build H too; gradient methods need only g.
        """
        if self._kernel is not None:
            return self._kernel.model(ev, hessian)
        full = self.full_hessian and hessian
        terms = [t for f in self.fields if (t := f.terms(ev.state, ev.prox, full)) is not None]
        return assemble(terms, self.nq, full, n_goal=len(self.goal_fields), hessian=hessian)

    def _units_hint(self, q: np.ndarray) -> str:
        """A hint for a start given in degrees, or "" when it does not look like one.

        It looks like degrees when some angle is beyond a half turn and the same numbers
        read as degrees are within every limit, or when some angle is beyond a full turn
        (no revolute joint of the shipped robots turns that far).
        """
        big = float(np.max(np.abs(q), initial=0.0))
        if big <= np.pi:
            return ""
        as_degrees = np.radians(q)
        if np.all(as_degrees >= self.robot.lower) and np.all(as_degrees <= self.robot.upper):
            shown = ", ".join(f"{v:.4g}" for v in as_degrees)
            return (f"; angles are in radians, and these look like degrees: read as degrees "
                    f"they would be [{shown}] rad, within the limits")
        if big > 2.0 * np.pi:
            return "; angles are in radians (a value beyond 2 pi looks like degrees)"
        return ""

    def check_start(self, q: np.ndarray) -> Evaluation:
        """Evaluate the start configuration and refuse one already in collision.

        Raises:
            InputError: If q has the wrong length or is not finite.
            CollisionAtStartError: If any pair is within its forbidden distance or a
                joint is outside its limits.
        """
        q = check_configuration(self, q, "robot.q0")
        ev = self.evaluate(q)
        c = ev.clearance
        if c.joints.size and c.joints.min() < 0:
            j = int(np.argmin(c.joints))
            raise CollisionAtStartError(
                "robot.q0",
                f"joint {j + 1} is at {q[j]:.4g} rad, outside its limits "
                f"[{self.robot.lower[j]:.4g}, {self.robot.upper[j]:.4g}] rad"
                f"{self._units_hint(q)}",
                float(c.joints.min()),
            )
        if c.pairs.size and c.pairs.min() <= 0:
            li, oi = np.unravel_index(int(np.argmin(c.pairs)), c.pairs.shape)
            raise CollisionAtStartError(
                "robot.q0",
                f"start is in collision: {self.robot.link_name(li)} is "
                f"{c.pairs[li, oi] + self.rho0:.4g} m "
                f"from {self.world.label(int(oi))}, inside rho0 = {self.rho0:.4g} m",
                float(c.pairs.min()),
            )
        if c.self_pairs.size and c.self_pairs.min() <= 0:
            k = int(np.argmin(c.self_pairs))
            a, b = self.world.pairs[k]
            raise CollisionAtStartError(
                "robot.q0",
                f"start is in self-collision: {self.robot.link_name(a)} and "
                f"{self.robot.link_name(b)} are within "
                f"field.self_collision.rho0 = {self.self_rho0:.4g} m",
                float(c.self_pairs.min()),
            )
        for f in self.fields:
            if isinstance(f, JointLimitRepulsion) and c.joints.size:
                j = int(np.argmin(c.joints))
                if c.joints[j] <= f.barrier.rho0:
                    raise CollisionAtStartError(
                        "robot.q0",
                        f"joint {j + 1} is {c.joints[j]:.4g} rad from its limit, within "
                        f"{f.barrier.name}.rho0 = {f.barrier.rho0:.4g} rad",
                        float(c.joints[j] - f.barrier.rho0),
                    )
        return ev


__all__ = ["Clearance", "Evaluation", "Problem"]
