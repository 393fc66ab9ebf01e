"""Checks that relate the parts of a problem, and a scene's checks of its goal and start.

Two layers, each rule in one of them only (the checks of single arguments are in
:mod:`newtonapf.validation`):

- Problem checks (:func:`check_problem`, run by every
  :class:`~newtonapf.problem.Problem`): the parts agree with each other (dimensions, the
  forbidden distances of the problem and of its fields).
- Goal and start checks: :func:`check_goal_reachable` refuses goals that are provably
  out of reach (the scene builder and :func:`newtonapf.solve` run it), and
  :func:`check_start_finite` a start whose potential, gradient or Hessian is not finite
  (naming the key that made it so; the scene builder runs it).

Every failure raises :class:`~newtonapf.errors.InputError` naming a key.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.assembly import assemble
from newtonapf.errors import InputError, UnreachableGoalError, keyed
from newtonapf.fields.field import Field
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.orientation import OrientationAttraction
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion
from newtonapf.validation import check_configuration, real


def _dim(group: Any) -> int | None:
    """Workspace dimension of an obstacle group, None when it does not say."""
    d = getattr(group, "dim", None)
    return d if isinstance(d, (int, np.integer)) else None


def check_problem(problem: Any) -> None:
    """Raise a typed error when the parts of a :class:`~newtonapf.problem.Problem` disagree.

    Checks: the goal, every obstacle group and the world are of the robot's dimension;
    an orientation goal has a spatial robot; ``rho0`` and ``self_rho0`` are finite,
    >= 0, and equal to the forbidden distance of every obstacle (self-collision) field;
    a joint-limit field has one limit per joint.

    Raises:
        InputError: Naming ``Problem.<argument>``.
    """
    robot, dim = problem.robot, problem.robot.dim
    real(problem.rho0, "Problem.rho0", "m", ge=0)
    real(problem.self_rho0, "Problem.self_rho0", "m", ge=0)
    if problem.world.robot is not robot:
        raise InputError("Problem.world", "was built for another robot")
    goal = np.asarray(problem.attraction.goal)
    if goal.shape != (dim,):
        raise InputError(
            "goal.position", f"has {goal.size} coordinates, but the robot works in {dim}-D"
        )
    for i, group in enumerate(problem.world.obstacles):
        d = _dim(group)
        if d is not None and d != dim:
            raise InputError(
                f"Problem.world.obstacles[{i}]",
                f"{type(group).__name__} are {d}-D, but the robot works in {dim}-D",
            )
    for f in problem.fields:
        if not isinstance(f, Field):
            raise InputError(
                "Problem.fields", f"every entry must be a Field, got {type(f).__name__}"
            )
        if isinstance(f, OrientationAttraction) and dim != 3:
            raise InputError("goal.orientation", f"needs a spatial robot, not a {dim}-D one")
        if isinstance(f, ObstacleRepulsion) and f.barrier.rho0 != problem.rho0:
            raise InputError(
                "Problem.rho0",
                f"is {problem.rho0:g} m, but the obstacle field's barrier has rho0 = "
                f"{f.barrier.rho0:g} m; leave rho0 out to take the barrier's",
            )
        if isinstance(f, SelfCollisionRepulsion) and f.barrier.rho0 != problem.self_rho0:
            raise InputError(
                "Problem.self_rho0",
                f"is {problem.self_rho0:g} m, but the self-collision field's barrier has "
                f"rho0 = {f.barrier.rho0:g} m; leave self_rho0 out to take the barrier's",
            )
        if isinstance(f, JointLimitRepulsion) and f.lower.shape != (robot.nq,):
            raise InputError(
                "JointLimitRepulsion.lower",
                f"has {f.lower.size} limits, the robot has {robot.nq} joints",
            )


# -- goal and start checks -----------------------------------------------------------------


def check_goal_reachable(problem: Any, tolerance: float) -> None:
    """Refuse a goal position that no configuration can reach within ``tolerance``.

    Two proofs, both conservative (a goal they pass may still be unreachable):

    - reach: the goal is farther from the centre of the robot's
      :meth:`~newtonapf.kinematics.base.Robot.reach_bound` ball than its radius plus the
      tolerance;
    - obstacles: with the goal frame anywhere within the tolerance of the goal, a capsule
      rigid with it (:meth:`~newtonapf.kinematics.base.Robot.ee_links`, axis ``e`` from the
      frame, radius ``r``) would be within ``rho0`` of an obstacle: the goal is at most
      ``rho0 + r - e - tolerance`` from the obstacle's surface (or inside it).

    Args:
        problem: The problem, with its obstacles at t = 0.
        tolerance: Goal tolerance [m].

    Raises:
        UnreachableGoalError: ``goal.position``, saying which proof failed.
    """
    robot = problem.robot
    goal = np.asarray(problem.attraction.goal, dtype=float)
    bound = robot.reach_bound()
    if bound is not None:
        center, radius = bound
        diff = goal - center
        scale = float(np.max(np.abs(diff), initial=0.0))
        d = scale * float(np.linalg.norm(diff / scale)) if scale > 0 else 0.0
        if d > radius + tolerance:
            where = ", ".join(f"{v:.4g}" for v in center)
            raise UnreachableGoalError(
                "goal.position",
                f"is out of reach: {d:.4g} m from the robot's first joint at [{where}], "
                f"beyond its reach of {radius:.4g} m (plus the goal tolerance {tolerance:g} m)",
            )
    links, offsets = robot.ee_links()
    if links.size == 0 or not problem.world.obstacles:
        return
    # The most a rigidly attached capsule can stay clear by: the goal frame within the
    # tolerance of the goal puts it at most e - r + tolerance + (goal's distance) away.
    # A nanometre of slack: a goal exactly on the boundary is unreachable too (clearances
    # must be > 0), and rounding must not let it through.
    margin = float(np.max(problem.rho0 + robot.radii[links] - offsets)) - tolerance + 1e-9
    if margin <= 0.0:
        return
    i = int(links[np.argmax(robot.radii[links] - offsets)])
    point = goal[None, :]
    offset = 0
    for group in problem.world.obstacles:
        with np.errstate(all="ignore"):
            rho, _ = group.contacts(point, point, np.zeros(1), 2.0 * margin, offset)
        rho = np.asarray(rho, dtype=float).reshape(-1)
        near = np.nonzero(rho <= margin)[0]
        if near.size:
            j = int(near[np.argmin(rho[near])])
            raise UnreachableGoalError(
                "goal.position",
                f"is {rho[j]:.4g} m from the surface of obstacles[{offset + j}]: with the "
                f"goal frame there, {robot.link_name(i)} (radius {robot.radii[i]:.4g} m) "
                f"would be inside the forbidden distance rho0 = {problem.rho0:g} m "
                f"(allowing the goal tolerance {tolerance:g} m)",
            )
        offset += group.count


def _finite_model(problem: Any, ev: Any, terms: list[Any] | None = None) -> str | None:
    """Which of potential, gradient and Hessian is not finite at ``ev`` (None: all are)."""
    if terms is None:
        if not np.isfinite(ev.value):
            return "potential"
        model = problem.model(ev)
    else:
        model = assemble(terms, problem.nq, problem.full_hessian, n_goal=len(terms))
    if not np.isfinite(model.value):
        return "potential"
    if not np.isfinite(model.g).all():
        return "gradient"
    if not (np.isfinite(model.hessian).all() and np.isfinite(model.scale)):
        return "Hessian"
    return None


def _unit_gain(field: Any) -> Any | None:
    """A copy of ``field`` with gain 1, or None when it has no gain this module knows."""
    out = copy.copy(field)
    if hasattr(field, "k_att"):
        out.k_att = 1.0
    elif hasattr(field, "k_ori"):
        out.k_ori = 1.0
    elif dataclasses.is_dataclass(getattr(field, "barrier", None)):
        out.barrier = dataclasses.replace(field.barrier, gain=1.0)
    else:
        return None
    return out


def _gain_key(field: Any) -> str:
    if hasattr(field, "k_att"):
        return "field.k_att"
    if hasattr(field, "k_ori"):
        return "field.k_ori"
    return f"{field.barrier.name}.gain"


def _culprit(problem: Any, ev: Any) -> tuple[str, str]:
    """(default key, what overflowed) for a start whose model is not finite."""
    state, full = ev.state, problem.full_hessian
    jac = state.ee_jacobian()
    kinematics = np.concatenate(
        [np.ravel(state.seg_a), np.ravel(state.seg_b), np.ravel(state.p_world_ee), np.ravel(jac)]
    )
    if not np.isfinite(kinematics).all() or not np.isfinite(jac.T @ jac).all():
        return "robot.link_length", "the robot's positions or Jacobian"
    for f in problem.fields:
        t = f.terms(state, ev.prox, full)
        if t is None:
            continue
        what = _finite_model(problem, ev, [t])
        if what is None:
            continue
        name = type(f).__name__
        unit = _unit_gain(f)
        if unit is not None:
            u = unit.terms(state, ev.prox, full)
            if u is not None and _finite_model(problem, ev, [u]) is None:
                return _gain_key(f), f"the {what} of {name}"
        if hasattr(f, "goal"):
            return "goal.position", f"the {what} of {name}"
        return "robot.q0", f"the {what} of {name}, this near its forbidden zone"
    return "robot.q0", "the sum of the fields"


def check_start_finite(
    problem: Any, q0: np.ndarray, names: Mapping[str, str] | None = None
) -> None:
    """Refuse a start whose potential, gradient or Hessian is not finite, naming the key.

    Evaluates the problem and its model once at ``q0`` (already checked safe by
    :meth:`~newtonapf.problem.Problem.check_start`). When something overflows, each field
    is evaluated alone, and again with gain 1, to find the key to blame: the gain
    (``field.k_att``, a barrier's ``<name>.gain``), the goal, the robot's lengths
    (``robot.link_length``), or the start itself.

    Args:
        problem: The problem.
        q0: (nq,) start configuration [rad].
        names: Default keys -> scene keys, as for :func:`newtonapf.errors.keyed`.

    Raises:
        InputError: Naming the key.
    """
    with np.errstate(all="ignore"), keyed(names or {}):
        q0 = check_configuration(problem, q0, "robot.q0")
        ev = problem.evaluate(q0)
        what = _finite_model(problem, ev)
        if what is None:
            return
        key, source = _culprit(problem, ev)
        raise InputError(
            key, f"makes the {what} at the start non-finite (overflow in {source}); "
            "use a smaller value",
        )


__all__ = ["check_goal_reachable", "check_problem", "check_start_finite"]
