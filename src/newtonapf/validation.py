"""Validation written once.

Three layers, each rule in one of them only:

- Argument checks (:func:`real`, :func:`array`): constructors use them on their own
  arguments and name each by its default key (``robot.link_length``, ``goal.position``);
  the scene layer renames those keys with :func:`newtonapf.errors.keyed` and repeats
  none of the rules.
- Problem checks (:func:`check_problem`, run by every
  :class:`~newtonapf.problem.Problem`): the parts agree with each other (dimensions, the
  forbidden distances of the problem and of its fields).
- Scene checks, run by the scene builder on the scene's own goal and start:
  :func:`check_goal_reachable` refuses goals that are provably out of reach at t = 0,
  and :func:`check_start_finite` a start whose potential, gradient or Hessian is not
  finite (naming the key that made it so). A Problem built through the API is not
  refused for its goal: a run may still be asked to go as near as it can.

Every failure raises :class:`~newtonapf.errors.InputError` naming a key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.errors import InputError

# -- argument checks ------------------------------------------------------------------------


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def real(
    value: Any,
    key: str,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    finite: bool = True,
) -> float:
    """``value`` as a float: a real number (not a bool, not a string), optionally bounded.

    Args:
        value: The value.
        key: Its key, for the message.
        unit: Unit shown in messages, e.g. ``"m"``.
        gt: Exclusive lower bound.
        ge: Inclusive lower bound.
        finite: Refuse ``nan`` and ``inf``.

    Raises:
        InputError: On anything else.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise InputError(key, f"must be a number{_unit(unit)}, got {type(value).__name__}")
    try:
        v = float(value)
    except OverflowError:  # An integer beyond the float range.
        v = math.inf if value > 0 else -math.inf
    if math.isnan(v) or (finite and math.isinf(v)):
        raise InputError(key, f"must be a finite number{_unit(unit)}, got {v}")
    if gt is not None and not v > gt:
        raise InputError(key, f"must be > {gt:g}{_unit(unit)}, got {v:g}")
    if ge is not None and not v >= ge:
        raise InputError(key, f"must be >= {ge:g}{_unit(unit)}, got {v:g}")
    return v


def array(
    value: Any,
    key: str,
    unit: str = "",
    *,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> np.ndarray:
    """``value`` as a float array, of ``shape`` (None entries match any length).

    Raises:
        InputError: When it is not numeric (strings, booleans, ragged lists), has the
            wrong shape, or holds ``nan`` (or ``inf`` when ``finite``).
    """
    try:
        a = np.asarray(value)
        if a.dtype.kind not in "iuf":
            raise TypeError
        a = a.astype(float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(key, f"must be numbers{_unit(unit)}") from None
    if shape is not None and (
        a.ndim != len(shape)
        or any(n is not None and n != m for n, m in zip(shape, a.shape, strict=True))
    ):
        want = "(" + ", ".join("n" if n is None else str(n) for n in shape) + ")"
        raise InputError(key, f"must have shape {want}, got {a.shape}")
    if np.isnan(a).any() or (finite and not np.isfinite(a).all()):
        raise InputError(key, f"must be finite numbers{_unit(unit)}")
    return a


def check_limit_order(lower: np.ndarray, upper: np.ndarray, key: str) -> None:
    """Refuse joint limits where some lower limit is not below its upper limit.

    Args:
        lower: (nq,) lower limits [rad].
        upper: (nq,) upper limits [rad].
        key: The key the error names.

    Raises:
        InputError: Naming the first such joint (1-based) and both limits.
    """
    bad = np.nonzero(~(np.asarray(lower) < np.asarray(upper)))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(
            key, f"joint {i + 1}: lower limit {lower[i]:g} must be below upper "
            f"limit {upper[i]:g} [rad]",
        )


def check_configuration(problem: Any, q: Any, key: str = "q") -> np.ndarray:
    """``q`` as an (nq,) float array of finite angles [rad] for ``problem``.

    Raises:
        InputError: On a wrong length, a non-number, ``nan`` or ``inf``.
    """
    q = array(q, key, "rad")
    if q.shape != (problem.nq,):
        raise InputError(key, f"has shape {q.shape}, expected ({problem.nq},) angles [rad]")
    if not np.isfinite(q).all():
        raise InputError(key, "must be finite numbers [rad]")
    return q


# -- problem checks -------------------------------------------------------------------------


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
    from newtonapf.fields.field import Field
    from newtonapf.fields.joint_limits import JointLimitRepulsion
    from newtonapf.fields.orientation import OrientationAttraction
    from newtonapf.fields.repulsion import ObstacleRepulsion
    from newtonapf.fields.self_collision import SelfCollisionRepulsion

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
                f"{f.barrier.rho0:g} m; they must be equal",
            )
        if isinstance(f, SelfCollisionRepulsion) and f.barrier.rho0 != problem.self_rho0:
            raise InputError(
                "Problem.self_rho0",
                f"is {problem.self_rho0:g} m, but the self-collision field's barrier has "
                f"rho0 = {f.barrier.rho0:g} m; they must be equal",
            )
        if isinstance(f, JointLimitRepulsion) and f.lower.shape != (robot.nq,):
            raise InputError(
                "JointLimitRepulsion.lower",
                f"has {f.lower.size} limits, the robot has {robot.nq} joints",
            )


# -- scene checks ---------------------------------------------------------------------------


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
        InputError: ``goal.position``, saying which proof failed.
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
            raise InputError(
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
            raise InputError(
                "goal.position",
                f"is {rho[j]:.4g} m from the surface of obstacles[{offset + j}]: with the "
                f"goal frame there, {robot.link_name(i)} (radius {robot.radii[i]:.4g} m) "
                f"would be inside the forbidden distance rho0 = {problem.rho0:g} m "
                f"(allowing the goal tolerance {tolerance:g} m)",
            )
        offset += group.count


def _finite_model(problem: Any, ev: Any, terms: list[Any] | None = None) -> str | None:
    """Which of potential, gradient and Hessian is not finite at ``ev`` (None: all are)."""
    from newtonapf.assembly import assemble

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
    import copy
    import dataclasses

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
    from newtonapf.errors import keyed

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


__all__ = [
    "array",
    "check_configuration",
    "check_goal_reachable",
    "check_problem",
    "check_start_finite",
    "real",
]


